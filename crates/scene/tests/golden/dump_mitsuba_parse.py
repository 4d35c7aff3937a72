# Dumps Mitsuba 3.9.1's parse of each scene (mi.parser.parse_file + transform_resolve) in a simple
# line format used as golden data by crates/scene/tests/mitsuba_golden.rs.
import mitsuba as mi, sys, os
mi.set_variant('scalar_rgb')
mi.set_log_level(mi.LogLevel.Error)  # warnings go to stdout and would mix with the dump
cfg = mi.parser.ParserConfig('scalar_rgb')
root = sys.argv[1]
out = []
CLS = {'Scene':'Scene','Shape':'Shape','BSDF':'Bsdf','Emitter':'Emitter','Sensor':'Sensor','Film':'Film',
       'ReconstructionFilter':'RFilter','Sampler':'Sampler','Integrator':'Integrator','Texture':'Texture',
       'Medium':'Medium','PhaseFunction':'Phase','Volume':'Volume'}
def f(x): return repr(float(x))
for rel in sys.argv[2:]:
    st = mi.parser.parse_file(cfg, os.path.join(root, rel))
    mi.parser.transform_resolve(cfg, st)
    out.append(f"file {rel}")
    for i, n in enumerate(st.nodes):
        cls = CLS[str(n.type).split('.')[-1]]
        ident = n.props.id() or '-'
        out.append(f"node {i} {cls} {n.props.plugin_name()} {ident} {n.file_index} {n.offset}")
        for k in n.props.keys():
            t = str(n.props.type(k)).split('.')[-1]
            v = n.props.get(k)
            name = '-' if k.startswith('_arg_') else k
            if t == 'ResolvedReference':
                out.append(f"child {name} {v.index()}")
            elif t == 'Integer': out.append(f"prop {k} int {v}")
            elif t == 'Float': out.append(f"prop {k} float {f(v)}")
            elif t == 'Bool': out.append(f"prop {k} bool {'true' if v else 'false'}")
            elif t == 'String': out.append(f"prop {k} string {v}")
            elif t == 'Vector': out.append(f"prop {k} vector {f(v[0])} {f(v[1])} {f(v[2])}")
            elif t == 'Color': out.append(f"prop {k} color {f(v[0])} {f(v[1])} {f(v[2])}")
            elif t == 'Transform':
                m = v.matrix
                out.append(f"prop {k} transform " + " ".join(f(m[r][c]) for r in range(4) for c in range(4)))
            elif t == 'Spectrum':
                if v.is_uniform():
                    out.append(f"prop {k} spectrum uniform {f(v.values[0])}")
                else:
                    wl, vals = list(v.wavelengths), list(v.values)
                    out.append(f"prop {k} spectrum {len(wl)} " + " ".join(f"{f(a)} {f(b)}" for a, b in zip(wl, vals)))
                    # Mitsuba's conversions: reflectance (bounded, d65), unbounded (d65), emission.
                    for use, b, d in (('reflectance', True, True), ('unbounded', False, True), ('emission', False, False)):
                        c = mi.spectrum_list_to_srgb(wl, vals, b, d)
                        out.append(f"srgb {k} {use} {f(c[0])} {f(c[1])} {f(c[2])}")
            else:
                out.append(f"prop {k} UNKNOWN {t}")
print("\n".join(out))
