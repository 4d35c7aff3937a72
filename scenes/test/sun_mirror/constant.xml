<scene version="3.0.0">
	<emitter type="constant">
		<rgb name="radiance" value="0.4, 0.5, 0.7" />
	</emitter>
</scene>
