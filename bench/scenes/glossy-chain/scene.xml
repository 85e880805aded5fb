<?xml version="1.0" encoding="utf-8"?>
<!-- glossy-chain (MIT, written for Speculum's bench): near-specular transport only. A small
     light, out of the frame on the left, shines on a rough aluminium plate (GGX alpha 0.03) that
     reflects it onto the floor, and through a rough glass sphere (alpha 0.05) that focuses it
     onto the floor; the camera sees the floor through a rough glass window (alpha 0.03). The
     chains are L G D G G E (plate caustic through the window) and L G G D G G E (sphere
     caustic through the window), next to their unwindowed versions L G D E and L G G D E. -->
<scene version="0.6.0">
	<integrator type="bdpt">
		<integer name="maxDepth" value="10"/>
	</integrator>

	<sensor type="perspective">
		<float name="fov" value="40"/>
		<transform name="toWorld">
			<lookat origin="0, 1.3, -4" target="0, 0.6, 0.2" up="0, 1, 0"/>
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

	<bsdf type="twosided" id="floor">
		<bsdf type="diffuse">
			<rgb name="reflectance" value="0.6, 0.6, 0.58"/>
		</bsdf>
	</bsdf>
	<bsdf type="twosided" id="wall">
		<bsdf type="diffuse">
			<rgb name="reflectance" value="0.45, 0.5, 0.4"/>
		</bsdf>
	</bsdf>
	<bsdf type="roughconductor" id="metal">
		<string name="material" value="Al"/>
		<string name="distribution" value="ggx"/>
		<float name="alpha" value="0.03"/>
	</bsdf>
	<bsdf type="roughdielectric" id="frosted-window">
		<string name="distribution" value="ggx"/>
		<float name="alpha" value="0.03"/>
		<float name="intIOR" value="1.5"/>
		<float name="extIOR" value="1.0"/>
	</bsdf>
	<bsdf type="roughdielectric" id="frosted-ball">
		<string name="distribution" value="ggx"/>
		<float name="alpha" value="0.05"/>
		<float name="intIOR" value="1.5"/>
		<float name="extIOR" value="1.0"/>
	</bsdf>

	<!-- Floor and back wall. -->
	<shape type="rectangle">
		<transform name="toWorld">
			<rotate x="1" angle="-90"/>
			<scale x="3" y="1" z="3"/>
		</transform>
		<ref id="floor"/>
	</shape>
	<shape type="rectangle">
		<transform name="toWorld">
			<scale x="3" y="2" z="1"/>
			<translate x="0" y="2" z="2"/>
		</transform>
		<ref id="wall"/>
	</shape>

	<!-- The plate, tilted to reflect the light onto the floor at about (0, 0, 0.2). -->
	<shape type="rectangle">
		<transform name="toWorld">
			<scale value="0.2"/>
			<lookat origin="1.0, 1.0, 0.2" target="0.041, 0.717, 0.2" up="0, 1, 0"/>
		</transform>
		<ref id="metal"/>
	</shape>

	<!-- The rough glass ball, floating. -->
	<shape type="sphere">
		<point name="center" x="-0.7" y="0.5" z="0.5"/>
		<float name="radius" value="0.3"/>
		<ref id="frosted-ball"/>
	</shape>

	<!-- The rough glass window in front of the camera's view of the floor. -->
	<shape type="cube">
		<transform name="toWorld">
			<scale x="0.7" y="0.5" z="0.03"/>
			<rotate y="1" angle="10"/>
			<translate x="-0.1" y="0.45" z="-1.5"/>
		</transform>
		<ref id="frosted-window"/>
	</shape>

	<!-- The small light, aimed at the plate. -->
	<shape type="rectangle">
		<transform name="toWorld">
			<scale value="0.1"/>
			<lookat origin="-1.8, 1.6, 0.2" target="1.0, 1.0, 0.2" up="0, 1, 0"/>
		</transform>
		<bsdf type="diffuse">
			<rgb name="reflectance" value="0, 0, 0"/>
		</bsdf>
		<emitter type="area">
			<rgb name="radiance" value="200, 190, 175"/>
		</emitter>
	</shape>
</scene>
