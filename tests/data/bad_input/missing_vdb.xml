<scene version="0.6.0">
  <sensor type="perspective">
    <float name="fov" value="45"/>
    <transform name="toWorld"><lookat origin="0, 0, -4" target="0, 0, 0" up="0, 1, 0"/></transform>
    <sampler type="independent"><integer name="sampleCount" value="4"/></sampler>
    <film type="hdrfilm"><integer name="width" value="16"/><integer name="height" value="16"/></film>
  </sensor>
  <medium type="heterogeneous" id="smoke">
    <volume name="density" type="gridvolume"><string name="filename" value="missing.vdb"/></volume>
    <volume name="albedo" type="constvolume"><float name="value" value="0.9"/></volume>
  </medium>
  <shape type="cube">
    <ref name="interior" id="smoke"/>
  </shape>
  <shape type="rectangle">
    <transform name="toWorld"><rotate x="1" angle="90"/><translate y="3"/></transform>
    <emitter type="area"><rgb name="radiance" value="4, 4, 4"/></emitter>
  </shape>
</scene>
