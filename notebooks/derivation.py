# ---
# jupyter:
#   jupytext:
#     formats: ipynb,py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#       format_version: '1.3'
#       jupytext_version: 1.19.8
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # From the energies to a reduced model: the derivation of the manipulator's equations
#
# This notebook walks through section 2.2 of the report (CMU-RI-TR-92-08, "Model Reduction of
# Flexible Manipulators") for the two-link Self-Mobile Space Manipulator, the way `flexred`
# does it: the kinetic energy $T$ (eq. 6) and the strain energy $U$ (eq. 7) are the *only*
# modelling input; everything else is derived from them by sympy and handed over as code.
#
# 1. the energies $T$, $U$ in the 13 generalized coordinates and the parameters;
# 2. Lagrange's equations (eq. 8), the linearization $M(\theta)\,\ddot q + K\,q = f$ (eq. 10)
#    and the condensed radial model $\bar M_r(\theta_3)$, $\bar K_r$ (eq. 12), compared with the
#    printed (corrected) matrices;
# 3. a change of one energy term (a twice as stiff link 2) and everything it changes downstream:
#    the radial matrices, the natural frequencies, the generated casadi functions (new source hash,
#    new cache entry) and a reduced model;
# 4. Example 2: the radial transfer matrix at $\theta_2 = \theta_3 = 60°$, compared with the
#    printed one at its 5 digits, the shifted balanced truncation to order 7 and Figure 4.
#
# The printed equations are damaged (OCR) and in places wrong; every correction is argued in
# `docs/errata.md` (sections "Section 2.2" and "Example 2"), which this notebook points to.
#
# Generated code goes to a **temporary cache directory** created here (`FLEXRED_CACHE_DIR`), so
# running the notebook leaves the user's cache alone.

# %%
import os
import pathlib
import tempfile
import time

_workdir = tempfile.TemporaryDirectory(prefix="flexred-derivation-")  # removed when the kernel exits
WORKDIR = pathlib.Path(_workdir.name)
os.environ["FLEXRED_CACHE_DIR"] = str(WORKDIR / "cache")  # read by codegen when cache_dir is not given

import numpy as np
import sympy as sp
from IPython.display import Image, Math, display

np.set_printoptions(precision=5, suppress=False, linewidth=110)


def show(label, expr):
    """Display ``label = expr`` as LaTeX."""
    display(Math(f"{label} = {sp.latex(expr)}"))


# %% [markdown]
# ## 1. The energies (report eqs. 6 and 7)
#
# The arm has three joints; link 2 and link 3 are massless flexible tubes (Euler-Bernoulli
# cantilevers) carrying a point mass $m_2$ at joint 3 and $m_3$ at the tip. Each link tip has two
# deflections $v_y, v_z$ and three small rotations $\varphi_x$ (torsion), $\varphi_y, \varphi_z$
# (bending), which gives the 13 generalized coordinates of eq. 8. The kinematics (frames,
# sign conventions) are documented in `models/manipulator/energies.py`.

# %%
from flexred.models.manipulator.energies import default_energies, mass_positions

t0 = time.perf_counter()
energies = default_energies()
print(f"energies built in {time.perf_counter() - t0:.2f} s")
show(r"q", sp.Matrix(energies.coordinates).T)
show(r"f", sp.Matrix(energies.generalized_forces).T)
print("physical parameters:", ", ".join(s.name for s in energies.parameters))
print("  (J: joint inertias [kg m^2], m: point masses [kg], l: lengths [m], Kb = EI/l^3 [N/m], Kt = G Ip/l [N m/rad])")

# %% [markdown]
# **Strain energy.** A massless link loaded only at its tip bends as an exact cubic, so its
# strain energy in the tip deflection $v$ and slope $s$ is $2K_b(3v^2 - 3\ell v s + \ell^2 s^2)$
# with $K_b = EI/\ell^3$, plus $\tfrac12 K_t\varphi_x^2$ for torsion. This is eq. 7 as it must
# read: the printed one lost squares and a factor 2 and has a sign that belongs to a left-handed
# rotation (errata S2.2-1).

# %%
show("U", energies.U)

# %% [markdown]
# **Kinetic energy.** $T = \tfrac12\sum_j J_j\dot\theta_j^2 + \tfrac12 m_2|\dot p_2|^2 +
# \tfrac12 m_3|\dot p_3|^2$ with the exact (nonlinear) positions of the two masses. The position
# of $m_2$ in the frame of joint 1 is short; that of $m_3$ and the whole $T$ are long, so only
# their size and the rigid-body part of $T$ (all deflections and their rates zero) are shown, as
# the rigid arm's $3\times3$ mass matrix $\partial^2 T/\partial\dot\theta^2$. Its (1,1) entry is the
# inertia about joint 1's axis, with the lever arm $\ell_x = \ell_2\cos\theta_2 + \ell_3\cos(\theta_2+\theta_3)$
# of the report (errata S2.2-2: joint 2 lies on joint 1's axis).

# %%
p2, p3 = mass_positions(energies.coordinates, energies.parameters, frame="joint1")
show(r"p_2", p2.T)
print(f"p_3: {sp.count_ops(p3)} operations;  T: {sp.count_ops(energies.T)} operations, "
      f"{len(energies.T.free_symbols)} symbols")
rigid = {s: 0 for s in energies.deflections}
rigid.update({v: 0 for q, v in zip(energies.coordinates, energies.velocities) if q in energies.deflections})
from flexred.models.manipulator.linearize import is_trig_zero, simplify_trig_rational

rates = [v for q, v in zip(energies.coordinates, energies.velocities) if q in energies.angles]
M_rigid = sp.hessian(energies.T.xreplace(rigid), rates).applyfunc(lambda x: simplify_trig_rational(x, energies.angles))
show(r"\frac{\partial^2 T}{\partial\dot\theta^2}\Big|_{\text{rigid}}", M_rigid)
th1, th2, th3 = energies.angles
J1, m2, m3, l2, l3 = (energies.symbol(n) for n in ("J1", "m2", "m3", "l2", "l3"))
lever_arm = l2 * sp.cos(th2) + l3 * sp.cos(th2 + th3)
assert is_trig_zero(M_rigid[0, 0] - (J1 + m2 * (l2 * sp.cos(th2)) ** 2 + m3 * lever_arm**2), energies.angles)

# %% [markdown]
# The condensed models of eqs. 11-12 are written in normalized parameters (time $\omega t$ with
# $\omega = \sqrt{K_{b3}/m_3}$, torques $\tau/(K_{b3}\ell_3^2)$):

# %%
for physical, normalized in energies.normalization.items():
    show(sp.latex(physical), normalized)

# %% [markdown]
# ## 2. Regenerating the equations
#
# ### 2.1 Lagrange's equations (eq. 8)
#
# $\frac{d}{dt}\frac{\partial T}{\partial\dot q_i} - \frac{\partial T}{\partial q_i} +
# \frac{\partial U}{\partial q_i} = f_i$ for the 13 coordinates, with $q, \dot q, \ddot q$ as
# independent symbols. They are long (the full nonlinear kinematics); nothing downstream needs
# them, but they can be exported (`flexred.models.manipulator.lagrange.export_equations`). The last three
# (link 3's tip rotations) contain no inertia at all: these coordinates carry no mass, their
# equations are static constraints, which is why they can be condensed out exactly (section 2.3).

# %%
from flexred.models.manipulator.lagrange import lagrange_equations

t0 = time.perf_counter()
equations = lagrange_equations(energies)
print(f"13 nonlinear equations derived in {time.perf_counter() - t0:.1f} s")
for q, r in zip(equations.coordinates, equations.residuals):
    print(f"  equation of {q.name:7s}: {sp.count_ops(r):6d} operations")
for q, r in list(zip(equations.coordinates, equations.residuals))[-3:]:
    show(rf"0 = r_{{{sp.latex(q)}}}", r)

# %% [markdown]
# ### 2.2 Linearization about a configuration at rest (eq. 10)
#
# About any $\theta = (\theta_1, \theta_2, \theta_3)$ at rest with zero deflection,
# $M(\theta) = \partial^2 T/\partial\dot q^2$ and $K = \partial^2 U/\partial q^2$ (the other terms
# of Lagrange's equations are at least quadratic in small quantities). $K$ is constant, $M$
# depends on $\theta_2, \theta_3$ and is singular: the six tip rotations move no mass.

# %%
from flexred.models.manipulator.symbolic import derive, symbolic_model

t0 = time.perf_counter()
derivation = derive(energies)  # linearization + condensation + normalization, cached per energies
print(f"linearized and condensed in {time.perf_counter() - t0:.1f} s")
lin = derivation.linearized
show("K", lin.K)
show(r"M_{\theta_3\theta_3}", simplify_trig_rational(lin.M[7, 7], energies.angles))
from flexred.models.manipulator.parameters import DEFAULT_PHYSICAL

values = {energies.symbol(n): v for n, v in DEFAULT_PHYSICAL.as_dict().items()}
values.update(zip(energies.angles, (0.3, 0.7, 1.1)))  # a generic configuration [rad]
M_numeric = np.array(lin.M.xreplace(values).evalf(), dtype=float)
print(f"M is {M_numeric.shape[0]}x{M_numeric.shape[1]}, rank {np.linalg.matrix_rank(M_numeric)} at a generic "
      "configuration: 13 - 6 massless tip rotations")

# %%
# %matplotlib inline
from matplotlib.figure import Figure

fig = Figure(figsize=(4.2, 4.2), layout="constrained")
ax = fig.subplots()
ax.spy(np.array([[x != 0 for x in lin.M.row(i)] for i in range(13)]), markersize=9)
names = [s.name for s in energies.coordinates]
ax.set_xticks(range(13), names, rotation=90)
ax.set_yticks(range(13), names)
ax.set_title("non-zero entries of M(θ)")
fig

# %% [markdown]
# ### 2.3 Static condensation: the radial model (eq. 12)
#
# In the adapted coordinates $\bar v_{y2} = v_{y2}/\ell_3$, $\bar v_{y3} = (v_{y3} +
# \ell_3\varphi_{z2})/\ell_3$ (and $\bar v_{z2}, \bar v_{z3}$ out of the plane, eq. 11) the mass
# matrix is block diagonal with a zero block for the six tip rotations. Their equations are
# static, $K_{ca} a + K_{cc} c = 0$, and eliminating them is exact (Schur complement). The
# in-plane part is the radial model, with $\bar q_r = [\theta_2, \bar v_{y2}, \theta_3, \bar v_{y3}]$
# and inputs $\bar\tau_2, \bar\tau_3$:

# %%
radial = symbolic_model("radial")
print("coordinates:", radial.coordinates, " inputs:", radial.inputs)
show(r"\bar M_r", radial.M)
show(r"\bar K_r", radial.K)
print("source hash of the radial model:", radial.source_hash[:16], "...")

# %% [markdown]
# **Comparison with the report.** Below, the matrices as printed in eq. 12 (read from the OCR
# text) and as corrected. The printed $\bar M_r$ is right. The printed $\bar K_r$ has
# $12k\ell(k\ell+3)/\Delta_2$ at (2,2), which should be $12k(k\ell^2+3)/\Delta_2$ (errata S2.2-5:
# with link 3 free of load, joint 3 must see link 2 as a cantilever of stiffness $3k$), and
# $-13k\ell/\Delta_2$ at (4,2), an OCR misreading of $-18k\ell/\Delta_2$ (errata S2.2-6: a Hessian is
# symmetric). Example 2's printed numbers confirm the corrected form (errata E2-2, E2-3).
# The entries are compared exactly, modulo $\sin^2 + \cos^2 = 1$ (`is_trig_zero`).

# %%
# the printed (OCR-read) and corrected eq. 12, kept with their provenance in the package
j1, j2, j3, m, l, k, kt = energies.normalized_parameters
from flexred.models.report.section22 import CORRECTED_KR as corrected_Kr
from flexred.models.report.section22 import PRINTED_KR as printed_Kr
from flexred.models.report.section22 import PRINTED_MR as printed_Mr

printed_Kr


def differing_entries(A, B):
    """1-based (row, column) of the entries where A and B differ as functions of θ."""
    return [(i + 1, j + 1) for i in range(A.rows) for j in range(A.cols) if not is_trig_zero(A[i, j] - B[i, j], energies.angles)]


print("M_r: derived vs printed, differing entries:", differing_entries(radial.M, printed_Mr))
print("K_r: derived vs printed, differing entries:", differing_entries(radial.K, printed_Kr))
print("K_r: derived vs corrected, differing entries:", differing_entries(radial.K, corrected_Kr))
assert differing_entries(radial.M, printed_Mr) == []
assert differing_entries(radial.K, printed_Kr) == [(2, 2), (4, 2)]
assert differing_entries(radial.K, corrected_Kr) == []

# %% [markdown]
# ## 3. Changing one energy term: a twice as stiff link 2
#
# Replace $K_{b2}$ by $2K_{b2}$ in $U$ (for instance a tube with twice the bending rigidity $EI$)
# and derive again. `Energies.with_energies` returns a modified copy; `derive` and
# `symbolic_model` take it like the default energies. The normalized parameter $k$ keeps its
# meaning $K_{b2}/K_{b3}$ of the *original* symbol, so the new model is the old one with $k$
# replaced by $2k$ -- a check of the whole chain.

# %%
Kb2 = energies.symbol("Kb2")
stiff = energies.with_energies(U=energies.U.subs(Kb2, 2 * Kb2))
t0 = time.perf_counter()
radial_stiff = symbolic_model("radial", stiff)
print(f"re-derived in {time.perf_counter() - t0:.1f} s")
show(r"\bar K_r^{\text{stiff}}", radial_stiff.K)

# %% [markdown]
# **Symbolic difference** of the radial matrices: the mass matrix is unchanged (only $U$ was
# changed), the stiffness matrix changes in the deflection entries only.

# %%
dM = (radial_stiff.M - radial.M).applyfunc(lambda x: simplify_trig_rational(x, energies.angles))
dK = (radial_stiff.K - radial.K).applyfunc(lambda x: simplify_trig_rational(x, energies.angles))
show(r"\Delta\bar M_r", dM)
show(r"\Delta\bar K_r", dK)
assert dM.is_zero_matrix
assert differing_entries(radial_stiff.K, radial.K.subs(k, 2 * k)) == []  # stiffer link 2 = k -> 2k

# %% [markdown]
# **Generated code.** `codegen` translates a `SymbolicModel` into a casadi function of
# $(\theta, p)$ and caches it under a key derived from the model's *source hash* (a hash of
# $T$, $U$, $f$ and the generator version). The modified energies have a new hash, so loading
# the modified model makes a new cache entry *beside* the default one: the cache keeps one entry
# per hash, so variants of the model "radial" do not evict each other. Every load says what the
# cache did (`cache_status`: new, changed, unchanged, repaired or rebuilt; `cache_report` adds
# the key, the previous hash and what was built). Loading the default model again finds its
# entry unchanged and builds nothing, and `flexred regen --check` agrees.

# %%
from flexred import codegen
from flexred.reduction.cli import main as flexred


def show(label, generated_model):
    report = generated_model.cache_report
    previous = report.previous_hash[:16] if report.previous_hash else "-"
    print(f"{label:<22} hash {generated_model.source_hash[:16]}  cache {report.status:<9} "
          f"(previous hash {previous}, built: {', '.join(report.rebuilt) or 'nothing'})")


generated = codegen.load("radial", backend="casadi", compile=False)  # default energies, into the temporary cache
print("cache:", generated.cache_report.directory)
show("default radial model:", generated)
generated_stiff = codegen.from_symbolic(radial_stiff, backend="casadi", compile=False)
show("stiffer link 2:", generated_stiff)
generated_again = codegen.load("radial", backend="casadi", compile=False)
show("default model again:", generated_again)
assert generated.cache_status == "new" and generated_stiff.source_hash != generated.source_hash
assert generated_stiff.cache_status == "changed" and generated_stiff.cache_report.previous_hash == generated.source_hash
assert generated_again.cache_status == "unchanged" and generated_again.cache_report.rebuilt == ()
assert flexred(["regen", "--check", "--no-compile", "--model", "radial"]) == 0  # the default entry is current

# %% [markdown]
# Both generated functions stay usable (each was loaded from its verified artefact). The
# natural frequencies at $\theta_3 = 60°$ with the default parameters (normalized, rad per unit
# of $\omega t$), and an independent check: the stiff model equals the default model evaluated
# with $k \to 2k$.

# %%
from flexred.models.manipulator.parameters import DEFAULT_NORMALIZED

params = DEFAULT_NORMALIZED
angles = np.deg2rad([0.0, 60.0, 60.0])
model = generated.second_order(angles, params)
model_stiff = generated_stiff.second_order(angles, params)
print("parameters:", params.as_dict())
print("natural frequencies, default link 2:", model.natural_frequencies())
print("natural frequencies, stiffer link 2:", model_stiff.natural_frequencies())
print("ratio (flexible modes):", model_stiff.natural_frequencies()[2:] / model.natural_frequencies()[2:])
M_k2, K_k2 = generated.M_K(angles, params.replace(k=2 * params["k"]))
assert np.allclose(model_stiff.M, M_k2, rtol=1e-13, atol=0) and np.allclose(model_stiff.K, K_k2, rtol=1e-13, atol=1e-13)

# %% [markdown]
# **A reduced model.** The radial model has two rigid-body modes (double poles at 0), so plain
# balanced truncation does not apply; the report's method (section 3) balances the *shifted*
# system $G(s + a)$, truncates, and shifts back. With $a = 0.2$ (the shift Example 2 used, see
# below) and order 7 (of 8 states):

# %%
from flexred.reduction import shifted_balanced_truncation

for label, full in (("default link 2", model), ("stiffer link 2", model_stiff)):
    result = shifted_balanced_truncation(full, order=7, shift=0.2)
    poles = np.linalg.eigvals(result.reduced.A)
    print(f"{label}: shifted Hankel singular values {result.hankel_singular_values}")
    print(f"    error bound on Re s = 0.2: {result.error_bound:.3e};  reduced poles "
          f"{np.array2string(np.sort_complex(poles), precision=4)}")

# %% [markdown]
# ## 4. Example 2: the radial model at $\theta_2 = \theta_3 = 60°$
#
# The report prints the transfer matrix $\mathrm{NUM}_{ij}/\mathrm{DEN}$ of the radial model (from
# input $j$ to output $i$: errata E2-1) and the 7th-order model $\mathrm{NR}_{ij}/\mathrm{DENR}$, but
# neither the parameters nor the shift. The default parameters of `flexred` are those identified
# from the print (errata E2-4; $j_1$ and $k_t$ do not enter the radial model). Here the transfer
# matrix $C(Ms^2 + K)^{-1}B$ of the generated model is compared with the print at the printed
# 5 significant digits: the denominator below, all 19 printed coefficients in the summary. The
# powers the report does not print must vanish; the computed ones are rounding noise of the
# polynomial arithmetic (below 1e-8 of the largest coefficient).

# %%
from flexred.models.manipulator.identify import second_order_transfer_coefficients, state_space_transfer_coefficients
from flexred.models.report import example2 as printed
from flexred.reduction.studies import example2

num, den = second_order_transfer_coefficients(model.M, model.K, model.B, model.C)
rows = example2.compare_with_print(num, den, printed.FULL_NUMERATORS, printed.FULL_DENOMINATOR)
print("DEN, highest power first:", np.array2string(den, precision=6))
for r in rows:
    if r["name"] == "DEN" and r["digits"] is not None:
        print(f"  s^{r['power']}: printed {r['printed']:.4e}, computed {r['computed']:.8e} -> "
              f"{r['rounded']:.4e} ({'equal' if r['ok'] else 'DIFFERENT'})")
printed_rows = [r for r in rows if r["digits"] is not None]
print(f"all printed NUM/DEN coefficients: {sum(r['ok'] for r in printed_rows)}/{len(printed_rows)} equal at 5 digits; "
      f"unprinted powers that vanish: {sum(r['ok'] for r in rows if r['digits'] is None and r['printed'] is None)}"
      f"/{sum(r['printed'] is None for r in rows)}")
assert all(r["ok"] for r in rows)

# %% [markdown]
# **The shift.** It is recovered from the printed $\mathrm{DENR}$: its $s^6$ coefficient is minus
# the sum of the reduced poles and moves monotonically with $a$. Identifying parameters and shift
# together from all 72 printed coefficients gives $a$ within a narrow interval around 0.2
# (errata E2-4).

# %%
full_fit, joint_fit = example2.identify_parameters_and_shift()
a_index = joint_fit.names.index("a")
shift = float(joint_fit.x[a_index])
print(f"recovered shift a = {shift:.7f}, feasible interval [{joint_fit.lower[a_index]:.7f}, {joint_fit.upper[a_index]:.7f}]")
identified = params.replace(**{n: float(v) for n, v in zip(joint_fit.names, joint_fit.x) if n != "a"})
print("jointly identified parameters:", {n: round(identified[n], 9) for n in ("j2", "j3", "m", "l", "k")})


def reduce_and_compare(full):
    """Shifted balanced truncation to order 7 at the recovered shift, compared with NR/DENR."""
    result = shifted_balanced_truncation(full, order=printed.REDUCED_ORDER, shift=shift)
    r_num, r_den = state_space_transfer_coefficients(result.reduced.A, result.reduced.B, result.reduced.C)
    rows = example2.compare_with_print(r_num, r_den, printed.REDUCED_NUMERATORS, printed.REDUCED_DENOMINATOR)
    return result, r_num, r_den, rows


model_identified = generated.second_order(angles, identified)
reduction_result, r_num, r_den, r_rows = reduce_and_compare(model_identified)
for r in r_rows:
    if r["name"] == "DENR" and r["digits"] is not None:
        print(f"  DENR s^{r['power']}: printed {r['printed']: .4e}, computed {r['computed']: .8e} "
              f"({'equal' if r['ok'] else 'DIFFERENT'} at 5 digits)")
r_printed = [r for r in r_rows if r["digits"] is not None]
print(f"all printed NR/DENR coefficients: {sum(r['ok'] for r in r_printed)}/{len(r_printed)} equal at 5 digits; "
      f"unprinted powers that vanish: {sum(r['ok'] for r in r_rows if r['printed'] is None)}/"
      f"{sum(r['printed'] is None for r in r_rows)}")
assert all(r["ok"] for r in r_rows)
reduced = reduction_result.reduced
poles = np.linalg.eigvals(reduced.A)
print("reduced poles with Re > 0:", np.array2string(poles[poles.real > 1e-6], precision=6))

# %% [markdown]
# The feasible set of (parameters, shift) is tiny (relative size ~1e-5), and the reduced model's
# coefficients are more sensitive than the full model's: rounded to 6 digits, the identified values
# lose 4 of the 53 $\mathrm{NR/DENR}$ coefficients. The package defaults
# (`DEFAULT_NORMALIZED`, `EXAMPLE2_SHIFT`) therefore keep 10 digits, and reproduce all of them:

# %%
from flexred.models.manipulator.parameters import EXAMPLE2_SHIFT

shift_identified = shift
shift = EXAMPLE2_SHIFT
_, _, _, rows_default = reduce_and_compare(model)
shift = shift_identified
print(f"package defaults: {sum(r['ok'] for r in rows_default if r['digits'] is not None)}/{len(r_printed)} "
      "printed NR/DENR coefficients equal at 5 digits")
assert all(r["ok"] for r in rows_default)

# %% [markdown]
# The full model has two double poles at 0 ($\mathrm{DEN} = s^4\cdot$quartic); the reduced one keeps
# only one of them ($\mathrm{DENR} = s^2\cdot$quintic) and has a real pole at $s \approx +0.141$: it
# is unstable, as is the report's own printed $\mathrm{DENR}$ -- contrary to its Remark 3
# (errata E2-9). On the horizon of Figure 4 ($\omega t \le 10$) the deflections agree to a few
# 1e-3; the rigid-body angles drift apart by a few per cent of their (growing) values.
#
# **Figure 4**: unit-step responses of the full (8 states) and the reduced (7 states) model, with
# the errors, drawn by the package's plotting function into the temporary directory.

# %%
reduced_model = example2.ReducedModel(
    A=np.asarray(reduced.A), B=np.asarray(reduced.B), C=np.asarray(reduced.C), num=r_num, den=r_den,
    hankel_singular_values=np.asarray(reduction_result.hankel_singular_values),
)
t, y_full, y_reduced = example2.step_responses(model_identified, reduced_model)
figure = example2.plot_step_responses(t, y_full, y_reduced, WORKDIR / "example2_figure4.png", shift=shift)
error = np.abs(y_reduced - y_full).max(axis=2)
print("largest |reduced - full| on the horizon, outputs (rows) x inputs (columns):")
print(error)
print("relative to the largest |full| response:")
print(error / np.abs(y_full).max(axis=2))
display(Image(filename=str(figure)))
