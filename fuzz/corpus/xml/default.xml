<?xml version="1.0" encoding="utf-8"?>
<!-- Speculum's default scene (MIT, written for this project): a glass sphere and a glass
     cylinder on a diffuse floor, lit by a small area light, so that the first picture already
     shows the transport this renderer is for: the caustics under the glass are what a path
     tracer finds only by chance (the speckles), and what the manifold methods will resolve. -->
<scene version="0.6.0">
	<default name="spp" value="64"/>
	<default name="res" value="480"/>

	<integrator type="path">
		<integer name="maxDepth" value="16"/>
	</integrator>

	<sensor type="perspective">
		<float name="fov" value="38"/>
		<transform name="toWorld">
			<lookat origin="0, 2.2, -6.5" target="0, 0.6, 0" up="0, 1, 0"/>
		</transform>
		<sampler type="sobol">
			<integer name="sampleCount" value="$spp"/>
		</sampler>
		<film type="hdrfilm">
			<integer name="width" value="$res"/>
			<integer name="height" value="360"/>
			<rfilter type="tent"/>
		</film>
	</sensor>

	<bsdf type="twosided" id="floor">
		<bsdf type="diffuse">
			<rgb name="reflectance" value="0.62, 0.6, 0.56"/>
		</bsdf>
	</bsdf>
	<bsdf type="twosided" id="wall">
		<bsdf type="diffuse">
			<rgb name="reflectance" value="0.35, 0.42, 0.55"/>
		</bsdf>
	</bsdf>
	<bsdf type="dielectric" id="glass">
		<float name="intIOR" value="1.5"/>
		<float name="extIOR" value="1.0"/>
	</bsdf>

	<!-- Floor and back wall. -->
	<shape type="rectangle">
		<transform name="toWorld">
			<rotate x="1" angle="-90"/>
			<scale x="6" y="1" z="6"/>
		</transform>
		<ref id="floor"/>
	</shape>
	<shape type="rectangle">
		<transform name="toWorld">
			<scale x="6" y="3" z="1"/>
			<translate x="0" y="3" z="3"/>
		</transform>
		<ref id="wall"/>
	</shape>

	<!-- Glass objects. -->
	<shape type="sphere">
		<point name="center" x="-0.8" y="0.75" z="0"/>
		<float name="radius" value="0.75"/>
		<ref id="glass"/>
	</shape>
	<shape type="cylinder">
		<point name="p0" x="1.0" y="0" z="0.4"/>
		<point name="p1" x="1.0" y="1.3" z="0.4"/>
		<float name="radius" value="0.45"/>
		<ref id="glass"/>
	</shape>
	<shape type="disk">
		<transform name="toWorld">
			<scale value="0.45"/>
			<rotate x="1" angle="-90"/>
			<translate x="1.0" y="1.3" z="0.4"/>
		</transform>
		<ref id="glass"/>
	</shape>

	<!-- An area light above and behind the camera's left. -->
	<shape type="rectangle">
		<transform name="toWorld">
			<scale value="0.9"/>
			<rotate x="1" angle="90"/>
			<translate x="-1.5" y="4.5" z="-1.5"/>
		</transform>
		<bsdf type="diffuse">
			<rgb name="reflectance" value="0, 0, 0"/>
		</bsdf>
		<emitter type="area">
			<rgb name="radiance" value="9, 8.3, 7.2"/>
		</emitter>
	</shape>
</scene>
