<?xml version="1.0" encoding="utf-8"?>
<!-- interior: an 8 x 3 x 6 m room lit only through a window (sun + sky) and by a small
     ceiling lamp; a wall splits it so the back half is lit indirectly. Checkerboard floor,
     one glossy (roughplastic) table top. Written for manylights' tests and benchmarks
     (CC0). Units metres; y up; window in the +x wall. -->
<scene version="3.0.0">
    <default name="spp" value="16"/>
    <default name="res" value="320"/>
    <default name="max_depth" value="8"/>
    <!-- the ceiling lamp's radiance (-D lamp=0,0,0: daylight alone) -->
    <default name="lamp" value="40, 36, 30"/>
    <integrator type="path">
        <integer name="max_depth" value="$max_depth"/>
    </integrator>
    <sensor type="perspective">
        <float name="fov" value="70"/>
        <string name="fov_axis" value="x"/>
        <transform name="to_world"><lookat origin="-3.6, 1.6, 2.7" target="1.5, 0.9, -1.5" up="0, 1, 0"/></transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm">
            <integer name="width" value="$res"/>
            <integer name="height" value="240"/>
            <rfilter type="box"/>
        </film>
    </sensor>

    <bsdf type="twosided" id="wall"><bsdf type="diffuse"><rgb name="reflectance" value="0.75, 0.72, 0.68"/></bsdf></bsdf>
    <bsdf type="twosided" id="ceiling"><bsdf type="diffuse"><rgb name="reflectance" value="0.8, 0.8, 0.8"/></bsdf></bsdf>
    <bsdf type="twosided" id="floor">
        <bsdf type="diffuse">
            <texture name="reflectance" type="checkerboard">
                <rgb name="color0" value="0.55, 0.42, 0.3"/>
                <rgb name="color1" value="0.35, 0.25, 0.18"/>
                <transform name="to_uv"><scale x="8" y="6"/></transform>
            </texture>
        </bsdf>
    </bsdf>
    <bsdf type="twosided" id="blue"><bsdf type="diffuse"><rgb name="reflectance" value="0.15, 0.25, 0.6"/></bsdf></bsdf>
    <bsdf type="twosided" id="tabletop">
        <bsdf type="roughplastic">
            <string name="distribution" value="ggx"/>
            <float name="alpha" value="0.2"/>
            <rgb name="diffuse_reflectance" value="0.5, 0.3, 0.15"/>
        </bsdf>
    </bsdf>

    <!-- floor and ceiling (8 x 6) -->
    <shape type="rectangle"><transform name="to_world"><scale x="4" y="3"/><rotate x="1" angle="-90"/></transform><ref id="floor"/></shape>
    <shape type="rectangle"><transform name="to_world"><scale x="4" y="3"/><rotate x="1" angle="90"/><translate y="3"/></transform><ref id="ceiling"/></shape>
    <!-- back (z = -3), front (z = 3), left (x = -4) walls -->
    <shape type="rectangle"><transform name="to_world"><scale x="4" y="1.5"/><translate y="1.5" z="-3"/></transform><ref id="wall"/></shape>
    <shape type="rectangle"><transform name="to_world"><scale x="4" y="1.5"/><rotate y="1" angle="180"/><translate y="1.5" z="3"/></transform><ref id="wall"/></shape>
    <shape type="rectangle"><transform name="to_world"><scale x="3" y="1.5"/><rotate y="1" angle="90"/><translate x="-4" y="1.5"/></transform><ref id="wall"/></shape>
    <!-- window wall (x = 4) with a 2 x 1.4 m opening: four panels around it -->
    <shape type="rectangle"><transform name="to_world"><scale x="3" y="0.45"/><rotate y="1" angle="-90"/><translate x="4" y="0.45"/></transform><ref id="wall"/></shape>
    <shape type="rectangle"><transform name="to_world"><scale x="3" y="0.35"/><rotate y="1" angle="-90"/><translate x="4" y="2.65"/></transform><ref id="wall"/></shape>
    <shape type="rectangle"><transform name="to_world"><scale x="1" y="0.7"/><rotate y="1" angle="-90"/><translate x="4" y="1.6" z="-2"/></transform><ref id="wall"/></shape>
    <shape type="rectangle"><transform name="to_world"><scale x="1" y="0.7"/><rotate y="1" angle="-90"/><translate x="4" y="1.6" z="2"/></transform><ref id="wall"/></shape>
    <!-- a dividing wall with a doorway: the back-left part is lit only indirectly -->
    <shape type="cube"><transform name="to_world"><scale x="0.08" y="1.5" z="1.2"/><translate x="-0.5" y="1.5" z="-1.8"/></transform><ref id="wall"/></shape>
    <shape type="cube"><transform name="to_world"><scale x="0.08" y="1.5" z="0.6"/><translate x="-0.5" y="1.5" z="1.2"/></transform><ref id="wall"/></shape>
    <shape type="cube"><transform name="to_world"><scale x="0.08" y="0.4" z="0.6"/><translate x="-0.5" y="2.6" z="0.0"/></transform><ref id="wall"/></shape>
    <!-- table: top and four legs; a sofa block -->
    <shape type="cube"><transform name="to_world"><scale x="0.9" y="0.03" z="0.5"/><translate x="1.8" y="0.75" z="-0.5"/></transform><ref id="tabletop"/></shape>
    <shape type="cube"><transform name="to_world"><scale x="0.04" y="0.36" z="0.04"/><translate x="1.0" y="0.36" z="-0.9"/></transform><ref id="wall"/></shape>
    <shape type="cube"><transform name="to_world"><scale x="0.04" y="0.36" z="0.04"/><translate x="2.6" y="0.36" z="-0.9"/></transform><ref id="wall"/></shape>
    <shape type="cube"><transform name="to_world"><scale x="0.04" y="0.36" z="0.04"/><translate x="1.0" y="0.36" z="-0.1"/></transform><ref id="wall"/></shape>
    <shape type="cube"><transform name="to_world"><scale x="0.04" y="0.36" z="0.04"/><translate x="2.6" y="0.36" z="-0.1"/></transform><ref id="wall"/></shape>
    <shape type="cube"><transform name="to_world"><scale x="0.4" y="0.4" z="1.2"/><translate x="-3.3" y="0.4" z="-1.5"/></transform><ref id="blue"/></shape>
    <shape type="sphere"><point name="center" x="-2.5" y="0.35" z="0.8"/><float name="radius" value="0.35"/><ref id="blue"/></shape>

    <!-- outside: ground below the window (so sky light bounces in) -->
    <shape type="rectangle"><transform name="to_world"><scale x="6" y="6"/><rotate x="1" angle="-90"/><translate x="10" y="-0.01"/></transform><ref id="wall"/></shape>
    <!-- ceiling lamp in the back room -->
    <shape type="rectangle">
        <transform name="to_world"><scale x="0.2" y="0.2"/><rotate x="1" angle="90"/><translate x="-2.5" y="2.98" z="-1.8"/></transform>
        <ref id="ceiling"/>
        <emitter type="area"><rgb name="radiance" value="$lamp"/></emitter>
    </shape>
    <emitter type="directional">
        <vector name="direction" x="-0.75" y="-0.45" z="-0.3"/>
        <rgb name="irradiance" value="6, 5.6, 5"/>
    </emitter>
    <emitter type="constant"><rgb name="radiance" value="0.6, 0.75, 1.0"/></emitter>
</scene>
