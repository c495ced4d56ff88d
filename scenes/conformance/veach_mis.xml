<scene version="3.0.0">
    <!-- conformance suite: a Veach-style MIS test, Mitsuba 3 twin of pbrt/veach_mis.pbrt -->
    <integrator type="path"><integer name="max_depth" value="4"/></integrator>
    <sensor type="perspective"><float name="fov" value="20"/><string name="fov_axis" value="smaller"/>
        <transform name="to_world"><lookat origin="28.3, 3.5, 0" target="0, 3.5, 0" up="0, 1, 0"/></transform>
        <film type="hdrfilm"><integer name="width" value="96"/><integer name="height" value="54"/><rfilter type="box"/></film>
    </sensor>
    <bsdf type="diffuse" id="grey"><rgb name="reflectance" value="0.5"/></bsdf>
    <shape type="rectangle"><transform name="to_world"><scale x="10" y="24"/><rotate x="1" angle="-90"/><translate x="5"/></transform><ref id="grey"/></shape>
    <shape type="rectangle"><transform name="to_world"><scale x="24" y="10"/><rotate y="1" angle="90"/><translate x="-5" y="10"/></transform><ref id="grey"/></shape>
    <shape type="cube"><transform name="to_world"><scale x="1.05" y="0.15" z="4"/><rotate z="1" angle="-50"/><translate x="0.3" y="4.1"/></transform>
        <bsdf type="twosided"><bsdf type="roughconductor"><string name="distribution" value="ggx"/><float name="alpha" value="0.01"/><rgb name="eta" value="0.200438, 0.924033, 1.102212"/><rgb name="k" value="3.912949, 2.452848, 2.142188"/></bsdf></bsdf></shape>
    <shape type="cube"><transform name="to_world"><scale x="1.05" y="0.15" z="4"/><rotate z="1" angle="-22"/><translate x="3.0" y="2.7"/></transform>
        <bsdf type="twosided"><bsdf type="roughconductor"><string name="distribution" value="ggx"/><float name="alpha" value="0.05"/><rgb name="eta" value="0.200438, 0.924033, 1.102212"/><rgb name="k" value="3.912949, 2.452848, 2.142188"/></bsdf></bsdf></shape>
    <shape type="cube"><transform name="to_world"><scale x="1.05" y="0.15" z="4"/><rotate z="1" angle="-11"/><translate x="7.1" y="1.8"/></transform>
        <bsdf type="twosided"><bsdf type="roughconductor"><string name="distribution" value="ggx"/><float name="alpha" value="0.1"/><rgb name="eta" value="0.200438, 0.924033, 1.102212"/><rgb name="k" value="3.912949, 2.452848, 2.142188"/></bsdf></bsdf></shape>
    <shape type="cube"><transform name="to_world"><scale x="1.05" y="0.15" z="4"/><rotate z="1" angle="-7"/><translate x="10.7" y="1.2"/></transform>
        <bsdf type="twosided"><bsdf type="roughconductor"><string name="distribution" value="ggx"/><float name="alpha" value="0.25"/><rgb name="eta" value="0.200438, 0.924033, 1.102212"/><rgb name="k" value="3.912949, 2.452848, 2.142188"/></bsdf></bsdf></shape>
    <shape type="sphere"><point name="center" value="0, 6.5, -2.8"/><float name="radius" value="1.0"/><emitter type="area"><rgb name="radiance" value="7.6"/></emitter></shape>
    <shape type="sphere"><point name="center" value="0, 6.5, 0.0"/><float name="radius" value="0.5"/><emitter type="area"><rgb name="radiance" value="30.4"/></emitter></shape>
    <shape type="sphere"><point name="center" value="0, 6.5, 2.7"/><float name="radius" value="0.15"/><emitter type="area"><rgb name="radiance" value="338.0"/></emitter></shape>
</scene>
