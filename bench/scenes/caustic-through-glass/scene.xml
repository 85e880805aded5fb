<?xml version="1.0" encoding="utf-8"?>
<!-- caustic-through-glass (MIT, written for Speculum's bench): a glass sphere hanging in an open
     box casts a caustic from a small ceiling light onto the floor; the right half of the view
     looks at that caustic through a tilted glass window. Through the window the caustic is
     L S S D S S E (the camera end is specular, so light tracing cannot reach the camera and the
     diffuse vertex must find the small light through the sphere); beside the window it is
     L S S D E. The sphere seen through the window is E S S S S D ... -->
<scene version="0.6.0">
	<integrator type="bdpt">
		<integer name="maxDepth" value="10"/>
	</integrator>

	<sensor type="perspective">
		<float name="fov" value="40"/>
		<transform name="toWorld">
			<lookat origin="0, 1.6, -4.5" target="0, 0.9, 0" up="0, 1, 0"/>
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

	<bsdf type="twosided" id="white">
		<bsdf type="diffuse">
			<rgb name="reflectance" value="0.7, 0.68, 0.64"/>
		</bsdf>
	</bsdf>
	<bsdf type="twosided" id="red">
		<bsdf type="diffuse">
			<rgb name="reflectance" value="0.6, 0.12, 0.08"/>
		</bsdf>
	</bsdf>
	<bsdf type="twosided" id="blue">
		<bsdf type="diffuse">
			<rgb name="reflectance" value="0.12, 0.2, 0.55"/>
		</bsdf>
	</bsdf>
	<bsdf type="dielectric" id="glass">
		<float name="intIOR" value="1.5"/>
		<float name="extIOR" value="1.0"/>
	</bsdf>

	<!-- The box: floor, ceiling, back wall, left and right walls (open towards the camera). -->
	<shape type="rectangle">
		<transform name="toWorld">
			<rotate x="1" angle="-90"/>
			<scale x="1.6" y="1" z="1.6"/>
		</transform>
		<ref id="white"/>
	</shape>
	<shape type="rectangle">
		<transform name="toWorld">
			<rotate x="1" angle="90"/>
			<scale x="1.6" y="1" z="1.6"/>
			<translate x="0" y="3" z="0"/>
		</transform>
		<ref id="white"/>
	</shape>
	<shape type="rectangle">
		<transform name="toWorld">
			<scale x="1.6" y="1.5" z="1"/>
			<translate x="0" y="1.5" z="1.6"/>
		</transform>
		<ref id="white"/>
	</shape>
	<shape type="rectangle">
		<transform name="toWorld">
			<scale x="1.6" y="1.5" z="1"/>
			<rotate y="1" angle="90"/>
			<translate x="-1.6" y="1.5" z="0"/>
		</transform>
		<ref id="red"/>
	</shape>
	<shape type="rectangle">
		<transform name="toWorld">
			<scale x="1.6" y="1.5" z="1"/>
			<rotate y="1" angle="-90"/>
			<translate x="1.6" y="1.5" z="0"/>
		</transform>
		<ref id="blue"/>
	</shape>

	<!-- The glass sphere, hanging above the floor. -->
	<shape type="sphere">
		<point name="center" x="0" y="1.1" z="0"/>
		<float name="radius" value="0.45"/>
		<ref id="glass"/>
	</shape>

	<!-- The glass window (a thin box) between the camera and the right half of the scene. -->
	<shape type="cube">
		<transform name="toWorld">
			<scale x="0.6" y="0.65" z="0.03"/>
			<rotate y="1" angle="15"/>
			<translate x="0.5" y="0.75" z="-1.8"/>
		</transform>
		<ref id="glass"/>
	</shape>

	<!-- A small light on the ceiling, left of the sphere, facing down. -->
	<shape type="rectangle">
		<transform name="toWorld">
			<scale value="0.25"/>
			<rotate x="1" angle="90"/>
			<translate x="-0.6" y="2.98" z="0"/>
		</transform>
		<bsdf type="diffuse">
			<rgb name="reflectance" value="0, 0, 0"/>
		</bsdf>
		<emitter type="area">
			<rgb name="radiance" value="22, 20.5, 18.5"/>
		</emitter>
	</shape>
</scene>
