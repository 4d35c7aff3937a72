<!-- Frosted pane in front of the glass-ball caustic (authored for this project, CC0): the floor,
     glass ball (r = 0.4, ior 1.5) and tiny spherical light of sdg-mirror-caustic, seen directly
     through a 1 cm glass pane whose far face is frosted (GGX roughdielectric, alpha =
     $pane_alpha, default 0.001) and whose near face is smooth. The caustic is
     L-S-S-D-T-S-E (T = the frosted face's glossy transmission): every camera path crosses the
     pane, so the eye vertex on the frosted face is the one that can be connected, and only
     through its transmitted lobe (culling: docs/algorithm.md §b.9).
     Parameters (Mitsuba 3 -D overrides): pane_alpha, light_radiance, spp, max_depth, resx, resy,
     integrator. Units: metres, y up. -->
<scene version="3.0.0">
	<default name="integrator" value="path" />
	<default name="spp" value="256" />
	<default name="resx" value="400" />
	<default name="resy" value="300" />
	<default name="max_depth" value="12" />
	<default name="pane_alpha" value="0.001" />
	<default name="light_radiance" value="10000" />

	<integrator type="$integrator">
		<integer name="max_depth" value="$max_depth" />
	</integrator>

	<sensor type="perspective">
		<string name="fov_axis" value="smaller" />
		<float name="fov" value="28" />
		<transform name="to_world">
			<lookat origin="0, 1.0, -2.2" target="-0.1, 0.15, -0.25" up="0, 1, 0" />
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

	<bsdf type="dielectric" id="GlassBSDF">
		<float name="int_ior" value="1.5" />
		<float name="ext_ior" value="1.0" />
	</bsdf>

	<bsdf type="roughdielectric" id="FrostedBSDF">
		<string name="distribution" value="ggx" />
		<float name="alpha" value="$pane_alpha" />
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

	<!-- pane: 2 m x 2 m, 1 cm thick, between the camera and the ball; normals point out of the
	     glass: the near (smooth) face toward the camera (-z), the far (frosted) face toward the
	     ball (+z) -->
	<shape type="rectangle" id="PaneNear">
		<transform name="to_world">
			<rotate y="1" angle="180" />
			<translate x="0" y="1.0" z="-1.51" />
		</transform>
		<ref id="GlassBSDF" />
	</shape>
	<shape type="rectangle" id="PaneFar">
		<transform name="to_world">
			<translate x="0" y="1.0" z="-1.5" />
		</transform>
		<ref id="FrostedBSDF" />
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
