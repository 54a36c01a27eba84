"""Mutation testing of the pure layers: one module's mutants against that module's tests.

mutmut (3.x) mutates the modules of ``[tool.mutmut] source_paths`` and runs the tests of
``pytest_add_cli_args_test_selection``. This script runs it once per module, each time
in a scratch copy of the project (``build/mutation/<module>/``) whose ``pyproject.toml``
restricts ``only_mutate`` to that module and the test selection to the test files listed
for it in ``[tool.drake_dmp.mutation]`` of the real ``pyproject.toml``. Results are
written to the copy's ``mutants/`` (each run starts afresh).

Usage (not part of CI; a full run takes about an hour on 2 cores)::

    nice -n 15 python tests/mutation.py                 # every module listed
    nice -n 15 python tests/mutation.py model/basis.py  # one module
    python tests/mutation.py --report                    # the scores of the last runs
    nice -n 15 python tests/mutation.py --sample 80 --seed 1 online/qp.py  # a sample

``--sample N --seed S`` runs a seeded random sample of N of the module's mutants (all of
them if it has no more): the mutants are generated first, N names drawn from the sorted
names with ``random.Random(S)``, and ``mutmut run`` is given exactly those. The report
then counts the sampled mutants as tested and the rest as "not checked".
``--survivors`` re-runs only the mutants that survived the last run of each module, in
its scratch copy, against the current tests and test lists (the library source of that
run is kept): how many of them new tests kill.

Equivalent mutants (no test can tell them from the original) are either excluded in the
source with ``# pragma: no mutate`` and a reason, or listed in
``[tool.drake_dmp.mutation_equivalent]`` of ``pyproject.toml`` as ``name = [line, reason]``:
``line`` is the mutated line as mutmut writes it (stripped; several joined by " / ", a
removed line as "-line"). The report counts such a mutant as
equivalent only while its mutation still changes exactly that line (mutmut numbers the
mutants of a function in order, so an edit of the function can renumber them); otherwise
it is reported as a stale entry and counted as an ordinary survivor.
"""

from __future__ import annotations

import argparse
import json
import random
import re
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BUILD = ROOT / "build" / "mutation"


def _settings() -> tuple[dict, dict[str, list[str]]]:
    data = tomllib.loads((ROOT / "pyproject.toml").read_text())
    return data, data["tool"]["drake_dmp"]["mutation"]


def _work_dir(module: str) -> Path:
    return BUILD / module.removesuffix(".py").replace("/", "_")


def _pyproject(
    data: dict, module: str, tests: list[str], timeout_multiplier: float | None = None
) -> str:
    pytest_options = data["tool"]["pytest"]["ini_options"]
    mutmut = dict(data["tool"]["mutmut"])
    if timeout_multiplier is not None:
        mutmut["timeout_multiplier"] = timeout_multiplier
    lines = ["[tool.pytest.ini_options]"]
    lines += [f"{key} = {json.dumps(value)}" for key, value in pytest_options.items()]
    lines.append("[tool.mutmut]")
    mutmut["only_mutate"] = [f"drake_dmp/{module}"]
    mutmut["pytest_add_cli_args_test_selection"] = tests
    lines += [f"{key} = {json.dumps(value)}" for key, value in mutmut.items()]
    return "\n".join(lines) + "\n"


# mutmut's own first step of `mutmut run` (mutmut/__main__.py, `_run`): the mutated copy
# and its .meta files, without running any test
_GENERATE = """
from os import makedirs
from mutmut.__main__ import create_mutants
from mutmut.configuration import config, get_mutants_dir
from mutmut.utils.file_utils import copy_also_copy_files, copy_src_dir, setup_source_paths
from mutmut.mutation.trampoline import set_mutant_under_test
set_mutant_under_test("mutant_generation")
config()
makedirs(get_mutants_dir(), exist_ok=True)
copy_src_dir()
copy_also_copy_files()
setup_source_paths()
create_mutants(1)
"""


def sample_names(names: list[str], size: int, seed: int) -> list[str]:
    """``size`` of ``names`` drawn with ``random.Random(seed)`` (all if there are no more).

    The draw is from the sorted names, so it depends only on the set of names, the size
    and the seed; the sample is returned sorted.

    Raises:
        ValueError: If ``size`` is not positive.
    """
    if size < 1:
        raise ValueError(f"size: expected a positive number of mutants, got {size}")
    ordered = sorted(set(names))
    if size >= len(ordered):
        return ordered
    return sorted(random.Random(seed).sample(ordered, size))


def _mutant_names(module: str) -> list[str]:
    meta = _work_dir(module) / "mutants" / "drake_dmp" / f"{module}.meta"
    return list(json.loads(meta.read_text())["exit_code_by_key"])


def run_module(
    module: str,
    tests: list[str],
    data: dict,
    max_children: int,
    sample: int | None = None,
    seed: int = 0,
    timeout_multiplier: float | None = None,
) -> int:
    """Runs mutmut on one module (or a seeded sample of its mutants) in its scratch copy."""
    work = _work_dir(module)
    work.mkdir(parents=True, exist_ok=True)
    # a fresh mutants/ each run: mutmut keeps a mutated copy it believes unchanged, which
    # can outlive the source it was made from
    for name in ("drake_dmp", "tests", "mutants"):
        if (work / name).exists():
            shutil.rmtree(work / name)
        if name != "mutants":
            shutil.copytree(ROOT / name, work / name, ignore=shutil.ignore_patterns("__pycache__"))
    # the installed layout: diagrams/ and models/ are drake_dmp.diagrams and .models
    for name in ("diagrams", "models"):
        shutil.copytree(
            ROOT / name, work / "drake_dmp" / name, ignore=shutil.ignore_patterns("__pycache__")
        )
    (work / "pyproject.toml").write_text(_pyproject(data, module, tests, timeout_multiplier))
    command = ["mutmut", "run", "--max-children", str(max_children)]
    if sample is not None:
        subprocess.check_call([sys.executable, "-c", _GENERATE], cwd=work)
        names = _mutant_names(module)
        chosen = sample_names(names, sample, seed)
        print(f"== {module}: sample of {len(chosen)} of {len(names)} mutants, seed {seed}")
        command += chosen
    print(f"== {module}: {' '.join(tests)}", flush=True)
    return subprocess.call(command, cwd=work)


def rerun_survivors(module: str, tests: list[str], data: dict, max_children: int) -> int:
    """Re-runs the last run's survivors of ``module`` against the current tests."""
    work = _work_dir(module)
    names = [key for key, status in _results(module).items() if status in ("survived", "no tests")]
    if not names:
        print(f"== {module}: no survivors to re-run", flush=True)
        return 0
    shutil.copytree(
        ROOT / "tests", work / "tests", dirs_exist_ok=True,
        ignore=shutil.ignore_patterns("__pycache__"),
    )  # fmt: skip
    timeout = tomllib.loads((work / "pyproject.toml").read_text())["tool"]["mutmut"]
    (work / "pyproject.toml").write_text(
        _pyproject(data, module, tests, timeout["timeout_multiplier"])
    )
    print(f"== {module}: re-running {len(names)} survivors: {' '.join(tests)}", flush=True)
    meta = work / "mutants" / "drake_dmp" / f"{module}.meta"
    before = json.loads(meta.read_text())["exit_code_by_key"]
    command = ["mutmut", "run", "--max-children", str(max_children), *sorted(names)]
    code = subprocess.call(command, cwd=work)
    # a changed test selection makes mutmut forget every result: the others are restored
    data = json.loads(meta.read_text())
    for key, exit_code in before.items():
        if key not in names:
            data["exit_code_by_key"][key] = exit_code
    meta.write_text(json.dumps(data))
    return code


def _mutated_lines(module: str) -> dict[str, list[str]]:
    """The lines each mutant of ``module`` adds (or, if none, removes as ``-line``)."""
    mutants = _work_dir(module) / "mutants" / "drake_dmp" / module
    spans_file = mutants.with_name(mutants.name + ".spans")
    if not spans_file.exists():
        return {}
    lines = mutants.read_text().splitlines()
    spans = json.loads(spans_file.read_text())["spans"]
    prefix = "drake_dmp." + module.removesuffix(".py").replace("/", ".") + "."

    def body(name):  # the stripped lines; a def line (names differ) is no change
        start, end = spans[name]
        return [line.strip() for line in lines[start:end] if not line.strip().startswith("def ")]

    out = {}
    for name in spans:
        if "__mutmut_orig" in name:
            continue
        orig = name.rsplit("__mutmut_", 1)[0] + "__mutmut_orig"
        if orig in spans:
            mutated, original = body(name), body(orig)
            added = [line for line in mutated if line not in set(original)]
            removed = ["-" + line for line in original if line not in set(mutated)]
            out[prefix + name] = added or removed
    return out


def _results(module: str) -> dict[str, str]:
    meta = _work_dir(module) / "mutants" / "drake_dmp" / f"{module}.meta"
    if not meta.exists():
        return {}
    from mutmut.stats import status_by_exit_code  # mutmut's own reading of its exit codes

    codes = json.loads(meta.read_text())["exit_code_by_key"]
    return {key: status_by_exit_code[code] for key, code in codes.items()}


def _equivalent(module: str, results: dict[str, str], listed: dict) -> tuple[dict, list]:
    """The listed equivalent mutants of ``module`` that still are what was listed."""
    changed = _mutated_lines(module)
    equivalent, stale = {}, []
    for name, (line, reason) in listed.items():
        if name not in results:
            continue
        if line.strip() == " / ".join(changed.get(name, ["?"])):
            equivalent[name] = reason
        else:
            stale.append(name)
    return equivalent, stale


def report(modules: list[str], listed: dict | None = None) -> None:
    """Prints killed / tested per module and per package, and the survivors."""
    packages: dict[str, list[int]] = {}
    for module in modules:
        results = _results(module)
        if not results:
            print(f"{module:32s} not run")
            continue
        equivalent, stale = _equivalent(module, results, listed or {})
        for name in equivalent:
            results.pop(name)
        # a mutant no test of the module runs counts as a survivor: the module's tests
        # cannot tell it from the original
        killed = sum(status in ("killed", "timeout") for status in results.values())
        tested = sum(
            status in ("killed", "timeout", "survived", "no tests") for status in results.values()
        )
        untested = len(results) - tested
        score = 100.0 * killed / tested if tested else float("nan")
        print(
            f"{module:32s} {killed:4d} / {tested:4d} killed  {score:5.1f} %"
            f"  ({untested} not checked, {len(equivalent)} equivalent)"
        )
        total = packages.setdefault(module.split("/")[0], [0, 0])
        total[0] += killed
        total[1] += tested
        for key, status in sorted(results.items()):
            if status in ("survived", "no tests"):
                print(f"    {status}: {key}" + (" (stale equivalence entry)" * (key in stale)))
        for key, reason in sorted(equivalent.items()):
            print(f"    equivalent: {key}: {reason}")
    for package, (killed, tested) in packages.items():
        print(
            f"package {package:24s} {killed:4d} / {tested:4d} killed  "
            f"{100.0 * killed / max(tested, 1):5.1f} %"
        )


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("modules", nargs="*", help="e.g. model/basis.py (default: all listed)")
    parser.add_argument("--report", action="store_true", help="only print the last results")
    parser.add_argument("--max-children", type=int, default=2)
    parser.add_argument("--sample", type=int, help="run a random sample of N mutants per module")
    parser.add_argument("--seed", type=int, default=0, help="the sample's seed (default 0)")
    parser.add_argument(
        "--survivors", action="store_true", help="re-run only the last run's survivors"
    )
    parser.add_argument(
        "--timeout-multiplier",
        type=float,
        help="mutmut's CPU-time limit per mutant, in multiples of the clean tests' time"
        " (default: [tool.mutmut] timeout_multiplier)",
    )
    args = parser.parse_args(argv)
    data, table = _settings()
    modules = [re.sub(r"^drake_dmp/", "", m) for m in args.modules] or list(table)
    unknown = [m for m in modules if m not in table]
    if unknown:
        parser.error(f"modules {unknown} have no test list in [tool.drake_dmp.mutation]")
    if args.survivors:
        for module in modules:
            rerun_survivors(module, table[module], data, args.max_children)
    elif not args.report:
        for module in modules:
            run_module(
                module, table[module], data, args.max_children,
                args.sample, args.seed, args.timeout_multiplier,
            )  # fmt: skip
    report(modules, data["tool"]["drake_dmp"].get("mutation_equivalent", {}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
