<!-- sdg-mirror-caustic (../../sdg-mirror-caustic/scene.xml, CC0) with every length multiplied by
     1000 (millimetres instead of metres): each shape's to_world ends in a uniform scale by 1000
     (spheres get one), and the camera's lookat points and clip distances are multiplied by 1000. Radiance is
     unchanged (it does not depend on the unit of length), so the image is the same; used by the
     scale-free-C test (crates/core/tests/bslc_integrator.rs). -->
<scene version="3.0.0">
	<default name="integrator" value="path" />
	<default name="spp" value="256" />
	<default name="resx" value="800" />
	<default name="resy" value="600" />
	<default name="max_depth" value="12" />
	<default name="mirror_alpha" value="0.0001" />
	<default name="light_radiance" value="10000" />

	<integrator type="$integrator">
		<integer name="max_depth" value="$max_depth" />
	</integrator>

	<!-- camera sits between the sphere and the mirror and looks down into the mirror: the frame is
	     filled by the mirror, so the floor, sphere and caustic are visible only as reflections -->
	<sensor type="perspective">
		<string name="fov_axis" value="smaller" />
		<float name="fov" value="36" />
		<!-- the defaults (0.01, 1e4) times 1000 -->
		<float name="near_clip" value="10" />
		<float name="far_clip" value="1e7" />
		<transform name="to_world">
			<lookat origin="0, 1600, -1000" target="0, 1134, -2000" up="0, 1, 0" />
		</transform>
		<sampler type="independent">
			<integer name="sample_count" value="$spp" />
		</sampler>
		<film type="hdrfilm">
			<integer name="width" value="$resx" />
			<integer name="height" value="$resy" />
			<string name="pixel_format" value="rgb" />
			<rfilter type="box" />
		</film>
	</sensor>

	<bsdf type="twosided" id="FloorBSDF">
		<bsdf type="diffuse">
			<rgb name="reflectance" value="0.8, 0.8, 0.8" />
		</bsdf>
	</bsdf>

	<!-- aluminium-like near-mirror (eta/k as in Bitterli's scenes); one-sided, faces +z -->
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

	<!-- floor: 6 m x 6 m at y = 0 -->
	<shape type="rectangle" id="Floor">
		<transform name="to_world">
			<rotate x="1" angle="-90" />
			<scale value="3" />
			<scale value="1000" />
		</transform>
		<ref id="FloorBSDF" />
	</shape>

	<!-- mirror: 3 m x 2 m vertical plane at z = -2, normal +z, bottom edge on the floor -->
	<shape type="rectangle" id="Mirror">
		<transform name="to_world">
			<scale x="1.5" y="1.0" z="1" />
			<translate x="0" y="1.0" z="-2.0" />
			<scale value="1000" />
		</transform>
		<ref id="MirrorBSDF" />
	</shape>

	<!-- caustic caster: glass ball lens (r = 0.4) whose focus lies close to the floor -->
	<shape type="sphere" id="GlassBall">
		<point name="center" x="0" y="0.65" z="0" />
		<float name="radius" value="0.4" />
		<transform name="to_world"><scale value="1000" /></transform>
		<ref id="GlassBSDF" />
	</shape>

	<!-- tiny spherical area light (r = 2 cm), above and behind the ball; not visible in the frame -->
	<shape type="sphere" id="Light">
		<point name="center" x="0.8" y="3.5" z="1.2" />
		<float name="radius" value="0.02" />
		<transform name="to_world"><scale value="1000" /></transform>
		<bsdf type="diffuse"><rgb name="reflectance" value="0" /></bsdf>
		<emitter type="area">
			<rgb name="radiance" value="$light_radiance, $light_radiance, $light_radiance" />
		</emitter>
	</shape>
</scene>
