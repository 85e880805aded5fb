<scene version="0.6.0">
  <include filename="self_include.xml"/>
</scene>
