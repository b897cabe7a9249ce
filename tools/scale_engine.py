"""Write the 6L50DF engine and reference files from the 9L50DF's, scaled with the cylinder count.

    python tools/scale_engine.py            # writes src/dftwin/data/engines/6L50DF/{engine,reference}.toml

The 6L50DF is the 9L50DF's cylinder six times (Wärtsilä 50DF product guide: 975 kW per cylinder at
514 rpm, 6L50DF 5 850 kW). Per-cylinder figures stay; the whole engine's gas path is scaled by 6/9
(see the header this writes). Run it after every re-calibration of ``engine_9l50df.toml`` (the
6L50DF then keeps the same per-cylinder calibration), then rebuild the 6L50DF's reference model:

    python tools/build_default_model.py --engine 6L50DF
"""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT / "src" / "dftwin" / "data"
OUT = DATA / "engines" / "6L50DF"
#: Cylinder-count ratio 6L / 9L [-].
R = 6 / 9

SPEC_HEADER = """\
# Wärtsilä 6L50DF mean-value twin: engine data and model calibration.
# Written by tools/scale_engine.py from engine_9l50df.toml: edit that file (or the tool), not this one.
#
# The 6L50DF is the 9L50DF's cylinder (bore 500 mm, stroke 580 mm, 975 kW per cylinder at 514 rpm)
# with six cylinders: 5 850 kW at 514 rpm (public: Wärtsilä 50DF product guide, rated outputs
# 6L50DF 5 850 kW / 9L50DF 8 775 kW at 514 rpm, 60 Hz). Built from engine_9l50df.toml:
#   - every per-cylinder figure (cycle, combustion, friction, fuel and gas admission per cylinder,
#     NOx, the tuned cycle constants) is the 9L50DF's: the same cylinder at the same speed;
#   - every figure of the whole engine's gas path is scaled with the cylinder count (x 6/9, tag
#     "scaled"): air and exhaust flow capacities (compressor design flow, turbine and waste-gate
#     flow coefficients, scavenge blow-through), receiver and gas-manifold volumes, GVU valve size,
#     the cooler design flow, the shaft inertia. Flow capacity x 6/9 at the same pressure ratios
#     keeps the turbocharger operating line where it is on the map (the same corrected-flow ratio
#     at every load), and the same per-cylinder air and fuel give the same BMEP, temperatures and
#     pressures;
#   - the turbocharger is a geometrically similar smaller unit: wheel diameter x sqrt(6/9) for
#     6/9 of the flow, so design speed x sqrt(9/6) (the same tip speed, hence the same map and
#     blade-speed ratio) and rotor inertia x (6/9)^2.5 (mass x D^3, radius of gyration x D),
#     estimate; its spool-up time is then x sqrt(6/9) of the 9L50DF's (stored energy x (6/9)^1.5
#     over power x 6/9);
#   - checked with the project's tools: `dftwin validate --engine 6L50DF` against
#     data/engines/6L50DF/reference.toml (reference_9l50df.toml bands scaled: extensive
#     quantities x 6/9, intensive ones unchanged).
# No 6L-specific maker figure beyond the rated output and the cylinder is public: every
# "scaled" value is an estimate."""

REF_HEADER = """\
# Reference data for the Wärtsilä 6L50DF twin: what to validate on.
# Written by tools/scale_engine.py from reference_9l50df.toml: edit that file (or the tool), not this one.
#
# Scaled from the 9L50DF reference (src/dftwin/data/reference_9l50df.toml, itself a copy of
# shared/reference/9l50df.toml of the dftwin steering repository) with the cylinder count:
#   "scaled"  - an extensive quantity of the 9L50DF (brake power, air flow, swept volume,
#               shaft inertia) x 6/9: the same cylinder, six of them, at the same speed;
#               an estimate (no per-load table of the 6L50DF is public);
#   unchanged - every intensive quantity (per-cylinder or specific: BSFC, BSEC, BMEP, lambda,
#               pressures, temperatures, NOx, CO2): the 9L50DF's band, an estimate for the 6L50DF
#               except the public and paper figures noted (the 50DF's 975 kW per cylinder and its
#               rated consumption; the paper's Table 1 gives them for the 9L50DF only).
# Public 6L50DF figures (Wärtsilä 50DF product guide): 6 cylinders, 500 x 580 mm, 5 850 kW at
# 514 rpm (975 kW/cyl, 60 Hz). Bands are [low, high]. Pressures absolute, temperatures K.
"""

#: (key, the section it follows, factor, format, how the factor reads) of the gas-path figures.
SCALED = [
    ("scavenge_flow_coefficient", "[cylinder]", R, "{:.6g}", "6/9"),
    ("gas_manifold_volume", "[fuel_system]", R, "{:.6g}", "6/9"),
    ("gvu_flow_coefficient", "[fuel_system]", R, "{:.6g}", "6/9"),
    ("design_speed", "[turbocharger]", (1 / R) ** 0.5, "{:.0f}", "sqrt(9/6) (same tip speed)"),
    ("inertia", "[turbocharger]", R ** 2.5, "{:.4g}", "(6/9)^2.5 (geometric similarity)"),
    ("design_flow", "[turbocharger.compressor]", R, "{:.6g}", "6/9"),
    ("flow_coefficient", "[turbocharger.turbine]", R, "{:.6g}", "6/9"),
    ("flow_coefficient", "[turbocharger.waste_gate]", R, "{:.6g}", "6/9"),
    ("design_flow", "[charge_air_cooler]", R, "{:.6g}", "6/9"),
    ("inlet_volume", "[receivers]", R, "{:.6g}", "6/9"),
    ("exhaust_volume", "[receivers]", R, "{:.6g}", "6/9"),
]


def _sub(pattern: str, repl: str, text: str) -> str:
    new, n = re.subn(pattern, repl, text, count=1, flags=re.M)
    if n != 1:
        raise SystemExit(f"scale_engine: {pattern!r} not found in the 9L50DF file: update tools/scale_engine.py")
    return new


def _as_float(text: str) -> str:
    return text if any(c in text for c in ".eE") else text + ".0"


def _scale_key(text: str, key: str, section: str, factor: float, fmt: str, note: str) -> str:
    start = text.index(section)
    m = re.compile(rf"^({re.escape(key)}\s*=\s*)([0-9.eE+-]+)([^\n]*)$", re.M).search(text, start)
    if m is None:
        raise SystemExit(f"scale_engine: {section} {key} not found")
    old = m.group(2)
    comment = m.group(3).strip().lstrip("#").strip()
    line = f"{m.group(1)}{_as_float(fmt.format(float(old) * factor))}  # scaled: {old} (9L50DF) x {note}, estimate; {comment}"
    return text[:m.start()] + line + text[m.end():]


def scale_spec(text: str) -> str:
    """The 6L50DF engine data file from the 9L50DF's text."""
    s = _sub(r"^# Wärtsilä 9L50DF mean-value twin: engine data and model calibration\.", SPEC_HEADER, text)
    s = _sub(r'^name = "Wärtsilä 9L50DF"', 'name = "Wärtsilä 6L50DF"', s)
    s = _sub(r"^cylinders = 9 .*$", "cylinders = 6                       # public: 50DF product guide, 6L50DF in-line six", s)
    s = _sub(r"^rated_power = 8775.0 .*$",
             "rated_power = 5850.0                # kW at MCR, public: 50DF product guide, 6L50DF 975 kW/cyl at 514 rpm (60 Hz)", s)
    m = re.search(r"^inertia = ([0-9.]+)[^\n]*\n((?:\s{20,}#[^\n]*\n)*)", s, flags=re.M)
    if m is None:
        raise SystemExit("scale_engine: [engine] inertia not found")
    j9 = float(m.group(1))
    s = s[:m.start()] + (
        f"inertia = {j9 * R:.6g}                   # kg m2 engine + generator, scaled: {j9:g} (9L50DF, tuned to the paper's "
        "U-1) x 6/9, estimate: the same\n"
        "                                    # inertia constant H = 2.3 s on 5.85 MW, so the same governor gains give the "
        "same speed response\n") + s[m.end():]
    for key, section, factor, fmt, note in SCALED:
        s = _scale_key(s, key, section, factor, fmt, note)
    s = s.replace("(8775 kW x 7300 kJ/kWh / (9 x 4.283 cycles/s))",
                  "(the 9L50DF's: 8775 kW x 7300 kJ/kWh / (9 x 4.283 cycles/s); per cylinder, the same for six)")
    s = s.replace("(src/dftwin/data/reference_9l50df.toml)",
                  "(the 9L50DF reference, src/dftwin/data/reference_9l50df.toml; unchanged per cylinder)")
    s = s.replace("estimate (TPL-class turbocharger for ~9 MW)", "(9L50DF: TPL-class turbocharger for ~9 MW)")
    return s


def _scaled_bands(m: re.Match) -> str:
    def fmt(x):
        return "[" + ", ".join(fmt(y) for y in x) + "]" if isinstance(x, list) else f"{x * R:.4g}"

    values = eval(m.group(2), {"__builtins__": {}})  # a TOML array of numbers is a Python literal
    note = m.group(3).split("#", 1)[1].strip()
    return f"{m.group(1)}{fmt(values)}   # scaled: the 9L50DF's x 6/9 ({note})"


def scale_reference(text: str) -> str:
    """The 6L50DF reference file from the 9L50DF's text."""
    s = REF_HEADER + "\n" + text[text.index("[engine]"):]
    s = _sub(r'^cylinders = 9 .*$', "cylinders = 6                      # public: 50DF product guide, 6L50DF", s)
    s = _sub(r"^rated_power = 8775.0 .*$",
             "rated_power = 5850.0               # kW at MCR, public: 50DF product guide (975 kW/cyl)", s)
    s = _sub(r"^(bsfc_diesel_100 = 190.0 .*)paper Table 1$", r"\1the 9L50DF's (paper Table 1): same cylinder, estimate", s)
    s = _sub(r"^(bsec_gas_100 = 7300.0 .*)paper Table 1$", r"\1the 9L50DF's (paper Table 1): same cylinder, estimate", s)
    s = _sub(r"^swept_volume_total = .*$", "swept_volume_total = 0.6833        # m3, derived: 6 * pi/4 * 0.5^2 * 0.58", s)
    s = _sub(r"^inertia_engine_generator = .*$",
             "inertia_engine_generator = [5333.0, 10667.0]  # kg m2, scaled: the 9L50DF band 8000-16000 x 6/9, estimate", s)
    s = re.sub(r"^brake_power = \[.*$", "brake_power = [5850.0, 4972.5, 4387.5, 2925.0, 1462.5]      # kW, derived: 5850 kW x load",
               s, flags=re.M)
    s = re.sub(r"^(charge_air_mass_flow = )(\[.*\])(\s+#.*)$", _scaled_bands, s, flags=re.M)
    s = s.replace("# kJ/kWh; 100 %: paper 7300 +-1.5 %", "# kJ/kWh; 100 %: the paper's 9L50DF 7300 +-1.5 %, same cylinder")
    s = s.replace("# g/kWh; 100 %: paper 190 +-1.5 %", "# g/kWh; 100 %: the paper's 9L50DF 190 +-1.5 %, same cylinder")
    s = s.replace("# g/kWh, derived from bsfc x 3.206", "# g/kWh, derived from bsfc x 3.206 (the 9L50DF band)")
    return s


def main() -> None:
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / "engine.toml").write_text(scale_spec((DATA / "engine_9l50df.toml").read_text(encoding="utf-8")), encoding="utf-8")
    (OUT / "reference.toml").write_text(scale_reference((DATA / "reference_9l50df.toml").read_text(encoding="utf-8")),
                                        encoding="utf-8")
    print(f"wrote {OUT / 'engine.toml'} and {OUT / 'reference.toml'}; now: python tools/build_default_model.py --engine 6L50DF")


if __name__ == "__main__":
    main()
