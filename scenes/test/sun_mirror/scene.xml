<!-- Sun, sky and glass-ball caustic seen in a near-mirror (authored for this project, CC0; the
     layout of sdg-mirror-caustic: 6 m floor, 3 m × 2 m GGX near-mirror at z = −2, glass ball
     r = 0.4, the camera looking down into the mirror, so the floor, ball and caustic are seen
     only as reflections). Lit by infinite emitters only, chosen by $sky:
       sun_envmap   - sun_sky.exr: a dim blue sky with a 2×2-texel sun 20° from the zenith toward
                      +z (importance-sampled envmap); the ball is smooth glass, so the caustic is
                      an env-S-S-D-G-E path (path tracing reaches it only by hitting the sun);
       constant     - a uniform sky (constant emitter), smooth glass ball;
       directional  - a sun as a directional emitter from the same direction; the ball is a
                      rough conductor instead (a delta-direction sun through smooth glass is a
                      caustic `path` cannot render, so a comparison with it would be meaningless).
     Parameters: sky, mirror_alpha (default 0.001), ball (GlassBSDF | MetalBSDF), max_depth,
     spp, resx, resy. Used by crates/core/tests/infinite_bidir.rs. Units: metres, y up. -->
<scene version="3.0.0">
	<default name="sky" value="sun_envmap" />
	<default name="ball" value="GlassBSDF" />
	<default name="spp" value="64" />
	<default name="resx" value="64" />
	<default name="resy" value="48" />
	<default name="max_depth" value="8" />
	<default name="mirror_alpha" value="0.001" />

	<integrator type="path">
		<integer name="max_depth" value="$max_depth" />
	</integrator>

	<sensor type="perspective">
		<string name="fov_axis" value="smaller" />
		<float name="fov" value="36" />
		<transform name="to_world">
			<lookat origin="0, 1.6, -1.0" target="0, 1.134, -2.0" up="0, 1, 0" />
		</transform>
		<sampler type="independent">
			<integer name="sample_count" value="$spp" />
		</sampler>
		<film type="hdrfilm">
			<integer name="width" value="$resx" />
			<integer name="height" value="$resy" />
			<rfilter type="box" />
		</film>
	</sensor>

	<bsdf type="twosided" id="FloorBSDF">
		<bsdf type="diffuse">
			<rgb name="reflectance" value="0.8, 0.8, 0.8" />
		</bsdf>
	</bsdf>

	<bsdf type="roughconductor" id="MirrorBSDF">
		<string name="distribution" value="ggx" />
		<float name="alpha" value="$mirror_alpha" />
		<rgb name="eta" value="1.65746, 0.880369, 0.521229" />
		<rgb name="k" value="9.22387, 6.26952, 4.837" />
	</bsdf>

	<bsdf type="dielectric" id="GlassBSDF">
		<float name="int_ior" value="1.5" />
		<float name="ext_ior" value="1.0" />
	</bsdf>

	<bsdf type="roughconductor" id="MetalBSDF">
		<string name="distribution" value="ggx" />
		<float name="alpha" value="0.2" />
	</bsdf>

	<shape type="rectangle">
		<transform name="to_world">
			<rotate x="1" angle="-90" />
			<scale value="3" />
		</transform>
		<ref id="FloorBSDF" />
	</shape>

	<shape type="rectangle">
		<transform name="to_world">
			<scale x="1.5" y="1.0" z="1" />
			<translate x="0" y="1.0" z="-2.0" />
		</transform>
		<ref id="MirrorBSDF" />
	</shape>

	<shape type="sphere">
		<point name="center" x="0" y="0.65" z="0" />
		<float name="radius" value="0.4" />
		<ref id="$ball" />
	</shape>

	<include filename="$sky.xml" />
</scene>
