<scene version='2.0.0'>
    <path value="../../mitsuba3-data-tests/common"/>

    <emitter type="constant"/>

    <include filename="fragments/sphere_grid.xml"/>
</scene>
