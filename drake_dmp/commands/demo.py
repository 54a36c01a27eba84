"""``drake-dmp demo``: the main job.

The 20-DoF Shadow hand, simulated in Drake, performs the tripod grasp on the large (65 mm)
cylinder twice, from an open and from a closed hand, with primitives learned from
demonstrations (learned on first use, then cached). The runs are shown live in Meshcat
(the URL is printed; nothing needs to be connected), played at real time, recorded and
saved as a self-contained HTML replay (``drake_dmp_demo.html`` by default), and a summary
is printed with PASS/FAIL per run (exit status 1 if a run fails). ``--wait`` keeps the
viewer up until Ctrl+C.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from drake_dmp.argtypes import output_file
from drake_dmp.commands.grasp import add_mode_argument, add_type_argument
from drake_dmp.hand.grasps import OBJECTS


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``demo`` options."""
    parser.add_argument(
        "--html",
        type=output_file(".html"),
        default=Path("drake_dmp_demo.html"),
        metavar="FILE",
        help="where to write the HTML replay (default drake_dmp_demo.html)",
    )
    parser.add_argument(
        "--wait", action="store_true", help="keep Meshcat up after the runs, until Ctrl+C"
    )
    parser.add_argument(
        "--fast", action="store_true", help="simulate as fast as possible (default: real time)"
    )
    add_mode_argument(parser)
    add_type_argument(parser, default="tripod")
    parser.add_argument(
        "--object", choices=OBJECTS, default="large", help="cylinder: large 65 mm, small 33 mm"
    )


def run(args: argparse.Namespace) -> int:
    """Run the demo."""
    from pydrake.geometry import StartMeshcat

    from drake_dmp.commands.grasp import summary_line, verdict
    from drake_dmp.diagrams.grasp_runs import run_grasps
    from drake_dmp.hand.grasps import load_grasps
    from drake_dmp.hand.primitives import learn_grasps

    meshcat = StartMeshcat()
    after = "stays up after the runs (--wait)" if args.wait else "closes after the runs"
    print(f"Meshcat: {meshcat.web_url()}  (open it to watch; it {after})", flush=True)
    library = load_grasps()
    grasp = library.grasp(args.type)
    learned = learn_grasps(library=library, progress=None)
    source = "from the cache" if learned.from_cache else f"in {learned.learn_seconds:.1f} s"
    print(
        f"primitives: {learned.n_problems} DoF problems (9 grasps x 20 DoF, D = 4, N = 5) {source}",
        flush=True,
    )
    results = run_grasps(
        grasp.key,
        args.object,
        ["open", "closed"],
        mode=args.mode,
        meshcat=meshcat,
        html=args.html,
        primitives=learned[grasp.key],
        library=library,
        realtime_rate=0.0 if args.fast else 1.0,
    )
    print(f"\n{grasp.name} grasp on the {args.object} cylinder ({args.mode}):")
    for r in results:
        print(f"  {summary_line(r)}\n    {verdict(r)}")
    print(f"HTML replay: {args.html.resolve()}")
    if args.wait:
        print(f"Meshcat stays up at {meshcat.web_url()}; press Ctrl+C to quit.", flush=True)
        try:
            while True:
                time.sleep(1.0)
        except KeyboardInterrupt:
            pass
    return 0 if all(r.success for r in results) else 1
