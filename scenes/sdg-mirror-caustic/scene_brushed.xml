<!-- SDG test scene, BRUSHED variant (authored for this project, CC0): scene.xml with an anisotropic
     near-mirror (GGX roughconductor, alpha_u = $mirror_alpha_u along the mirror's horizontal axis,
     default 0.0001; alpha_v = $mirror_alpha_v along its vertical axis, default 0.01), for the
     anisotropic culling lobes (docs/algorithm.md §b.8). Otherwise identical: a caustic cast by a
     glass sphere on a diffuse floor, lit by a tiny spherical light, and seen ONLY through the
     mirror. Every visible pixel is an E-G-... path; the caustic itself is
     L-S-S-D-G-E (S = smooth dielectric interfaces, D = diffuse floor, G = near-specular glossy mirror).
     Parameters (Mitsuba 3 -D overrides): mirror_alpha_u, mirror_alpha_v, light_radiance, spp,
     max_depth, resx, resy, integrator.  Units: metres, y up. -->
<scene version="3.0.0">
	<default name="integrator" value="path" />
	<default name="spp" value="256" />
	<default name="resx" value="800" />
	<default name="resy" value="600" />
	<default name="max_depth" value="12" />
	<default name="mirror_alpha_u" value="0.0001" />
	<default name="mirror_alpha_v" value="0.01" />
	<default name="light_radiance" value="10000" />

	<integrator type="$integrator">
		<integer name="max_depth" value="$max_depth" />
	</integrator>

	<!-- camera sits between the sphere and the mirror and looks down into the mirror: the frame is
	     filled by the mirror, so the floor, sphere and caustic are visible only as reflections -->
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
			<string name="pixel_format" value="rgb" />
			<rfilter type="box" />
		</film>
	</sensor>

	<bsdf type="twosided" id="FloorBSDF">
		<bsdf type="diffuse">
			<rgb name="reflectance" value="0.8, 0.8, 0.8" />
		</bsdf>
	</bsdf>

	<!-- brushed aluminium-like near-mirror (eta/k as in Bitterli's scenes); one-sided, faces +z -->
	<bsdf type="roughconductor" id="MirrorBSDF">
		<string name="distribution" value="ggx" />
		<float name="alpha_u" value="$mirror_alpha_u" />
		<float name="alpha_v" value="$mirror_alpha_v" />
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
		</transform>
		<ref id="FloorBSDF" />
	</shape>

	<!-- mirror: 3 m x 2 m vertical plane at z = -2, normal +z, bottom edge on the floor -->
	<shape type="rectangle" id="Mirror">
		<transform name="to_world">
			<scale x="1.5" y="1.0" z="1" />
			<translate x="0" y="1.0" z="-2.0" />
		</transform>
		<ref id="MirrorBSDF" />
	</shape>

	<!-- caustic caster: glass ball lens (r = 0.4) whose focus lies close to the floor -->
	<shape type="sphere" id="GlassBall">
		<point name="center" x="0" y="0.65" z="0" />
		<float name="radius" value="0.4" />
		<ref id="GlassBSDF" />
	</shape>

	<!-- tiny spherical area light (r = 2 cm), above and behind the ball; not visible in the frame -->
	<shape type="sphere" id="Light">
		<point name="center" x="0.8" y="3.5" z="1.2" />
		<float name="radius" value="0.02" />
		<bsdf type="diffuse"><rgb name="reflectance" value="0" /></bsdf>
		<emitter type="area">
			<rgb name="radiance" value="$light_radiance, $light_radiance, $light_radiance" />
		</emitter>
	</shape>
</scene>
