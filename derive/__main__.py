"""`python -m derive OUTDIR`: run every derivation and write the generated modules (make derive)."""
import sys
import time
from pathlib import Path

from . import codegen, dynamics, kinematics, layout, regressor

MODULES = (
    ("kinematics", kinematics, "Kinematics of one 3-RRRT leg: D-H frames, closed-form IK, FK constraint."),
    ("dynamics", dynamics, "Dynamics of one cut-open 3-RRRT leg: joint motion from the platform's, Newton-Euler."),
    ("regressor", regressor, "The dynamic regressor of the closed 3-RRRT chain: tau = Y pi, by virtual work."),
)


def generate(out):
    """Write generated/ into `out` and print each function's op count; returns {module: FunctionSpecs}.

    The tests keep the returned expressions, so that one derivation serves all of them.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "__init__.py").write_text(codegen.banner("derive/__main__.py") + '"""CasADi builders derived by SymPy."""\n')
    (out / "_helpers.py").write_text(codegen.emit_helpers())
    (out / "layout.py").write_text(layout.emit())
    (out / "parameters.py").write_text(layout.emit_constants("derive/regressor.py", regressor.PARAMETERS_DOC,
                                                             regressor.parameter_constants()))
    specs = {}
    for name, module, doc in MODULES:
        start = time.perf_counter()
        specs[name] = module.derive()
        text, counts = codegen.emit_module(f"derive/{name}.py", doc, specs[name])
        (out / f"{name}.py").write_text(text)
        for fname, ops in counts.items():
            print(f"  rrrt_{fname}: {ops} ops")
        print(f"{name}: {time.perf_counter() - start:.1f} s -> {out / (name + '.py')}")
    # the emitted regressor against the emitted cut-open legs, closed by a dense solve
    print(f"regressor: Y pi + tau_force = the cut-chain inverse dynamics to {regressor.check_emitted(out):.1e} "
          "(relative, random states)")
    return specs


def main(argv):
    generate(argv[1] if len(argv) > 1 else "generated")


if __name__ == "__main__":
    main(sys.argv)
