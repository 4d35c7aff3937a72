<scene version="3.0.0">
	<!-- the direction of propagation: from 20° off the zenith on the +z side, as the envmap sun -->
	<emitter type="directional">
		<vector name="direction" value="0, -0.9396926, -0.3420201" />
		<rgb name="irradiance" value="3, 3, 3" />
	</emitter>
</scene>
