"""The wire layouts in apps/common/lcm_wire.hpp against lcm-gen's reading of
the .lcm files (the generated Python's __slots__, __typenames__ and
__dimensions__): same types, same fields in the same order, same element
types and dimensions, and every variable dimension a bounded length field.

    check_wire_layouts.py <wire_layouts executable>   (PYTHONPATH: the build's python/)
"""
import subprocess
import sys

import rectify

WIRE_PRIM = {"int8_t": "int8", "boolean": "int8", "byte": "int8", "int16_t": "int16", "int32_t": "int32",
             "int64_t": "int64", "float": "float", "double": "double", "string": "string"}


def main() -> int:
    out = subprocess.run([sys.argv[1]], check=True, capture_output=True, text=True).stdout
    layouts = {}
    for line in out.splitlines():
        type_name, field, prim, dims, *rest = line.split()
        layouts.setdefault(type_name, []).append((field, prim, dims, rest))
    generated = {n: getattr(rectify, n) for n in dir(rectify)
                 if isinstance(getattr(rectify, n), type) and hasattr(getattr(rectify, n), "_get_packed_fingerprint")}
    failures = []
    if sorted(layouts) != sorted(generated):
        failures.append("types: lcm_wire.hpp has %s, lcm-gen made %s" % (sorted(layouts), sorted(generated)))
    for name in sorted(set(layouts) & set(generated)):
        cls = generated[name]
        want = []
        for slot, typ, dim in zip(cls.__slots__, cls.__typenames__, cls.__dimensions__):
            if typ not in WIRE_PRIM:
                failures.append("%s.%s: type %s is not one lcm_wire.hpp checks" % (name, slot, typ))
                continue
            if dim is None:
                d = "-"
            elif len(dim) == 1:
                d = str(dim[0])
            else:
                failures.append("%s.%s: multi-dimensional arrays are not checked by lcm_wire.hpp" % (name, slot))
                continue
            want.append((slot, WIRE_PRIM[typ], d))
        got = [(f, p, d) for f, p, d, _ in layouts[name]]
        if got != want:
            failures.append("%s: lcm_wire.hpp layout\n    %s\n  lcm-gen\n    %s" % (name, got, want))
        bounded = {f for f, _, _, rest in layouts[name] if rest and rest[0].startswith("length<=")}
        for f, _, d in want:
            if not d.isdigit() and d != "-" and d not in bounded:
                failures.append("%s.%s: dimension %s is not a bounded length field" % (name, f, d))
    for f in failures:
        print("FAIL " + f, file=sys.stderr)
    if not failures:
        print("wire layouts match the .lcm files: %s" % ", ".join(
            "%s (%d fields)" % (n, len(layouts[n])) for n in sorted(layouts)))
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
