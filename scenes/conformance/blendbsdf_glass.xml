<scene version="3.0.0">
    <!-- conformance suite: blendbsdf_glass (blendbsdf of smooth glass and diffuse (a delta part), weight 0.3); written by tools/conformance/make_scenes.py -->
    <integrator type="path">
        <integer name="max_depth" value="6"/>
    </integrator>
    <sensor type="perspective">
        <float name="fov" value="40"/>
        <transform name="to_world">
            <lookat origin="0, 1.3, 4" target="0, 0.45, 0" up="0, 1, 0"/>
        </transform>
        <sampler type="independent">
            <integer name="sample_count" value="64"/>
        </sampler>
        <film type="hdrfilm">
            <integer name="width" value="80"/>
            <integer name="height" value="60"/>
            <rfilter type="box"/>
        </film>
    </sensor>
    <bsdf type="diffuse" id="grey">
        <rgb name="reflectance" value="0.55, 0.55, 0.55"/>
    </bsdf>
    <bsdf type="diffuse" id="warm">
        <rgb name="reflectance" value="0.7, 0.45, 0.3"/>
    </bsdf>
    <shape type="rectangle">
        <transform name="to_world">
            <scale value="4"/>
            <rotate x="1" angle="-90"/>
        </transform>
        <ref id="grey"/>
    </shape>
    <shape type="rectangle">
        <transform name="to_world">
            <scale value="4"/>
            <translate z="-1.5"/>
        </transform>
        <ref id="warm"/>
    </shape>
    <shape type="rectangle">
        <transform name="to_world">
            <scale value="0.6"/>
            <rotate x="1" angle="90"/>
            <translate x="0.6" y="2.6" z="0.8"/>
        </transform>
        <emitter type="area">
            <rgb name="radiance" value="18, 16, 13"/>
        </emitter>
    </shape>
    <shape type="sphere">
        <point name="center" value="0, 0.5, 0"/>
        <float name="radius" value="0.5"/>
        <bsdf type="blendbsdf"><float name="weight" value="0.3"/><bsdf type="dielectric"/><bsdf type="diffuse"><rgb name="reflectance" value="0.8, 0.5, 0.2"/></bsdf></bsdf>
    </shape>
</scene>
