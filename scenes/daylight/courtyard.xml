<?xml version="1.0"?>
<!-- A small courtyard under Mitsuba 3's sunsky: a ground, two walls, a block and a ball.
     $sun and $sky scale the sun and the sky (the tests render each alone). Mitsuba 3.9.1
     renders it as it is; its +z-up sky is turned to this scene's +y up. -->
<scene version="3.0.0">
    <default name="spp" value="64"/>
    <default name="res_x" value="96"/>
    <default name="res_y" value="72"/>
    <default name="sun" value="1"/>
    <default name="sky" value="1"/>
    <integrator type="path"><integer name="max_depth" value="4"/></integrator>
    <sensor type="perspective">
        <float name="fov" value="50"/>
        <transform name="to_world"><lookat origin="7, 5, 9" target="0, 0.6, 0" up="0, 1, 0"/></transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm">
            <integer name="width" value="$res_x"/><integer name="height" value="$res_y"/>
            <rfilter type="box"/>
        </film>
    </sensor>
    <bsdf type="diffuse" id="ground"><rgb name="reflectance" value="0.45, 0.42, 0.38"/></bsdf>
    <bsdf type="diffuse" id="wall"><rgb name="reflectance" value="0.7, 0.7, 0.68"/></bsdf>
    <bsdf type="diffuse" id="red"><rgb name="reflectance" value="0.6, 0.15, 0.1"/></bsdf>
    <shape type="rectangle">
        <transform name="to_world"><scale value="8"/><rotate x="1" angle="-90"/></transform>
        <ref id="ground"/>
    </shape>
    <shape type="cube">
        <transform name="to_world"><scale x="4" y="1.5" z="0.2"/><translate x="0" y="1.5" z="-3"/></transform>
        <ref id="wall"/>
    </shape>
    <shape type="cube">
        <transform name="to_world"><scale x="0.2" y="1.5" z="3"/><translate x="-4" y="1.5" z="0"/></transform>
        <ref id="wall"/>
    </shape>
    <shape type="cube">
        <transform name="to_world"><scale value="0.6"/><translate x="-1" y="0.6" z="0"/></transform>
        <ref id="red"/>
    </shape>
    <shape type="sphere">
        <point name="center" x="1.2" y="0.8" z="1"/><float name="radius" value="0.8"/>
        <ref id="wall"/>
    </shape>
    <emitter type="sunsky">
        <vector name="sun_direction" x="0.55" y="0.6" z="0.58"/>
        <float name="turbidity" value="3"/>
        <float name="sun_scale" value="$sun"/>
        <float name="sky_scale" value="$sky"/>
        <transform name="to_world"><rotate x="1" angle="-90"/></transform>
    </emitter>
</scene>
