<scene version="0.6.0">
  <include filename="include_cycle_b.xml"/>
</scene>
