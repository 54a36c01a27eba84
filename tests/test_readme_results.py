"""The README's quoted results, asserted just above the quoted figures.

The Fig. 10/11 figures and the grasp bound are checked through the commands in
``test_commands.py``; here Table 2 (``drake-dmp bench learning``, 30 LASA shapes, N = 5:
mean reproduced position MSE fixed 2.77, optimised 0.82, refined 0.17, movement-primitives
1.62, pydmps 34.5 mm²) on two shapes whose values order the methods as the 30-shape means
do. The full run takes ~8 min on 2 shared cores and is not a test; its per-shape values at
this commit (GShape: 3.520, 1.306, 0.1971, 3.150, 65.16; Sshape: 4.779, 1.853, 0.3113,
3.444, 84.19; measured on main 8a2e18e, with the ridge term of the weight fits) are
pinned at 5 % (SLSQP and the peers' solvers are deterministic here; the margin covers
BLAS/platform rounding), and the README's "refined is 4-10x better".
"""

import pytest

from drake_dmp.bench import learning as bench_learning

MEASURED = {  # position MSE, mm², at N = 5
    "GShape": {"fixed": 3.520, "optimized": 1.306, "refined": 0.1971,
               "movement_primitives": 3.150, "pydmps": 65.16},
    "Sshape": {"fixed": 4.779, "optimized": 1.853, "refined": 0.3113,
               "movement_primitives": 3.444, "pydmps": 84.19},
}  # fmt: skip
ORDER = ["refined", "optimized", "movement_primitives", "fixed", "pydmps"]  # Table 2's means


@pytest.fixture(scope="module")
def mse():
    result = bench_learning.run_benchmark(list(MEASURED), [5])
    out = {}
    for case in result.cases:
        out.setdefault(case.shape, {})[case.method] = case.position_mse
    return out


@pytest.mark.slow
@pytest.mark.parametrize("shape", list(MEASURED))
def test_table2_ordering(mse, shape):
    values = [mse[shape][m] for m in ORDER]
    assert values == sorted(values), dict(zip(ORDER, values, strict=True))


@pytest.mark.slow
@pytest.mark.parametrize("shape", list(MEASURED))
def test_table2_magnitudes(mse, shape):
    for method, value in MEASURED[shape].items():
        assert mse[shape][method] == pytest.approx(value, rel=0.05), method
    assert 4.0 <= mse[shape]["optimized"] / mse[shape]["refined"] <= 10.0
