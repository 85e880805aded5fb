<?xml version="1.0" encoding="utf-8"?>
<!-- glass-of-water (MIT, written for Speculum's bench): a closed cylinder of water (eta 1.33)
     stands on a diffuse table in front of a red block and a wall; a small light between the
     camera and the water, out of the frame, throws the water's caustic onto the table behind
     it. The camera sees that caustic through the water (L S S D S S E, with the bottom cap an
     extra interface on some paths), the block through the water (E S S D L) and the caustic's
     edges directly (L S S D E). -->
<scene version="0.6.0">
	<integrator type="bdpt">
		<integer name="maxDepth" value="10"/>
	</integrator>

	<sensor type="perspective">
		<float name="fov" value="40"/>
		<transform name="toWorld">
			<lookat origin="0, 1.2, -3.5" target="0, 0.5, 0" up="0, 1, 0"/>
		</transform>
		<sampler type="independent">
			<integer name="sampleCount" value="16"/>
		</sampler>
		<film type="hdrfilm">
			<integer name="width" value="160"/>
			<integer name="height" value="120"/>
			<rfilter type="gaussian"/>
		</film>
	</sensor>

	<bsdf type="twosided" id="table">
		<bsdf type="diffuse">
			<rgb name="reflectance" value="0.65, 0.55, 0.42"/>
		</bsdf>
	</bsdf>
	<bsdf type="twosided" id="wall">
		<bsdf type="diffuse">
			<rgb name="reflectance" value="0.5, 0.55, 0.6"/>
		</bsdf>
	</bsdf>
	<bsdf type="twosided" id="block">
		<bsdf type="diffuse">
			<rgb name="reflectance" value="0.7, 0.1, 0.08"/>
		</bsdf>
	</bsdf>
	<bsdf type="dielectric" id="water">
		<float name="intIOR" value="1.33"/>
		<float name="extIOR" value="1.0"/>
	</bsdf>

	<!-- Table top and back wall. -->
	<shape type="rectangle">
		<transform name="toWorld">
			<rotate x="1" angle="-90"/>
			<scale x="2.5" y="1" z="2.5"/>
		</transform>
		<ref id="table"/>
	</shape>
	<shape type="rectangle">
		<transform name="toWorld">
			<scale x="2.5" y="1.5" z="1"/>
			<translate x="0" y="1.5" z="2"/>
		</transform>
		<ref id="wall"/>
	</shape>

	<!-- The water: a cylinder with both caps (outward normals), its bottom just above the table. -->
	<shape type="cylinder">
		<point name="p0" x="0" y="0.002" z="0"/>
		<point name="p1" x="0" y="0.9" z="0"/>
		<float name="radius" value="0.35"/>
		<ref id="water"/>
	</shape>
	<shape type="disk">
		<transform name="toWorld">
			<scale value="0.35"/>
			<rotate x="1" angle="-90"/>
			<translate x="0" y="0.9" z="0"/>
		</transform>
		<ref id="water"/>
	</shape>
	<shape type="disk">
		<transform name="toWorld">
			<scale value="0.35"/>
			<rotate x="1" angle="90"/>
			<translate x="0" y="0.002" z="0"/>
		</transform>
		<ref id="water"/>
	</shape>

	<!-- A red block behind the water, to the right. -->
	<shape type="cube">
		<transform name="toWorld">
			<scale value="0.15"/>
			<rotate y="1" angle="30"/>
			<translate x="0.35" y="0.15" z="1.0"/>
		</transform>
		<ref id="block"/>
	</shape>

	<!-- A small light above and in front of the water, aimed at it. -->
	<shape type="rectangle">
		<transform name="toWorld">
			<scale value="0.075"/>
			<lookat origin="0.5, 1.6, -1.5" target="0, 0.45, 0" up="0, 1, 0"/>
		</transform>
		<bsdf type="diffuse">
			<rgb name="reflectance" value="0, 0, 0"/>
		</bsdf>
		<emitter type="area">
			<rgb name="radiance" value="300, 285, 260"/>
		</emitter>
	</shape>
</scene>
