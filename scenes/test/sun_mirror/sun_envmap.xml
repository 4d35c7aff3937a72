<scene version="3.0.0">
	<emitter type="envmap">
		<string name="filename" value="sun_sky.exr" />
	</emitter>
</scene>
