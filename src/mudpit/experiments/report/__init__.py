"""The reproduction report: ``mudpit report --runs RUNS --out OUT [--reps N]``.

:func:`write_report` finds every run under ``RUNS`` (each direct subdirectory that is a ``mudpit train``
run directory, holding a ``checkpoint.json``, or a ``mudpit export`` directory, holding a
``policy.json``; ``RUNS`` itself when it is one), evaluates each on the interpolation and extrapolation
sets (the mean-action policy of every seed of a run, or of the exported seeds:
:func:`mudpit.experiments.evaluation.trained.evaluate_trained`) beside the reference controllers (the
recovery heuristic, the ceiling without the planner, and the open-loop straight climb and steering
oscillations of :data:`~mudpit.experiments.report.runs.OPEN_LOOP`), and writes

* ``OUT/report.md`` and ``OUT/report.html`` (one self-contained page: its figures are embedded as
  base64 PNG data, nothing else is needed to view it), with the figures also as ``OUT/figures/*.png``;
* ``OUT/eval/<run>.<set>.json`` and ``OUT/eval/{heuristic,ceiling}.<set>.json``: each evaluation's
  result dict with the key it was computed under (the checkpoint's identity and progress and the state's
  SHA-256, or an export's actor SHA-256 and run description; the vehicle world, the MDP, the scenarios,
  the bootstrap replications). A rerun reuses an
  evaluation whose key still matches, so regenerating a report costs only its figures; a retrained run,
  another world or another scenario subset is evaluated again;
* ``OUT/typical/``: the trajectories of the three typical pits of Section 4.5.1 (``mudpit view`` replays
  them), cached likewise, and ``OUT/typical/<pit>.html``, their 3-D replay on each pit.

The sections follow the paper's Section 4: Table 6, training curves (Fig. 14), S.R. and A.E.T. per set
(Figs. 15-16), S.R. per difficulty tercile (Fig. 17), the ablations (Figs. 18-20), the typical pits
(Figs. 21-32), the performance maps and climb heights of the extrapolation set (Figs. 33-38, Tables 7-8)
and a verdict on each of the paper's claims, with the paired statistics, each policy's S.R. beyond the
straight climb's pits and the sensitivity runs before the typical pits.

Decisions the paper leaves open:

* **An export** is a run of its exported seeds: its Table 6 row, training curve (from the log the export
  carries; an export written before exports carried one says its curve is missing) and typical pits
  are a run's, so the shipped TAMPO policy is reported as a one-seed run, and an export of every seed
  (``mudpit export --seeds all``) as its training run would be.
* **Several runs of one algorithm.** Every run gets its own Table 6 row; the figures and the verdict use,
  per (algorithm, variant), the run with the most seeds (then the most environment steps, then the name).
* **Reference controllers** run in the MDP the runs were trained in (all runs of one report must share
  it: comparing policies that faced different episodes says nothing), so the floor and the ceiling are
  measured on the same episodes as the policies.
* **Late phase** of training: the last 20 % of the environment steps, the paper's episodes 8k-10k of
  10k (Fig. 14's inset). Its claim (TAMPO's late-phase mean R_TAE is the highest) is decided by the
  rule below with the seeds' late-phase means as the scores of one task.
* **Cost**: docs/benchmarks.md gives what a first report and one regenerated from the cache took.
* ``--sets`` and ``--scenario-limit N`` restrict the evaluation (a quick look, the tests).
* ``--no-ceiling`` (``ceiling=False``) leaves the ceiling and the open-loop references out: the ceiling
  runs the whole scripted manoeuvre family and the heuristic on every pit, so it dominates a report of
  one run; ``mudpit run`` leaves them out to stay short, and such a report says so.
* **Sensitivity runs.** The representative of an (algorithm, variant) is the run with the fewest
  ``--set`` overrides of the defaults (then the most seeds, the most steps). A run with other overrides
  than its representative (another alpha_0, say) probes a setting: it has no Table 6 row; its own
  section lists it beside the representative, with S.R. intervals and the rank TAMPO would have with
  that setting, and the verdict says whether TAMPO's rank holds across those settings.
* **Paired statistics** of full TAMPO against each baseline and each ablation: the probability of
  improvement and the S.R. difference, each with its 95 % stratified-bootstrap CI, in one table.
* **Replays**: ``OUT/typical/<pit>.html``, the `mudpit view` page of every representative run's seed 0
  and the heuristic on that typical pit, linked from its section.
* **Verdict rule** (:func:`verdict_of`): a claim "A beats B" is *supported* when the 95 %
  stratified-bootstrap CI of the probability of improvement P(A > B) on success lies above 0.5, *not
  supported* when it lies below 0.5, *inconclusive* otherwise, and "inconclusive (n seeds)" when either
  side has fewer than two seeds (a bootstrap over one seed has no spread) or a run is missing. A gap
  claim ("A's S.R. exceeds B's by G points") is decided from the CI of our S.R. difference: supported
  when it holds G and excludes 0, not supported when it excludes G, inconclusive when it holds both.

The package, in the order a report is made: :mod:`.runs` finds the runs, :mod:`.cache` evaluates them
(or reuses a cached evaluation), :mod:`.verdicts` holds the rules, :mod:`.document` writes Markdown and
HTML, :mod:`.sections`, :mod:`.typical` and :mod:`.maps` draw the sections, and :mod:`.write` puts them
in one document. A new section is a function ``(doc, chosen, results, ...)`` in a sections module,
called from :func:`write_report`.
"""

from mudpit.experiments.report.cache import EVAL_SETS, evaluation_path
from mudpit.experiments.report.document import SET_TITLES
from mudpit.experiments.report.typical import TYPICAL_FIGURES, typical_path
from mudpit.experiments.report.write import write_report

__all__ = ["EVAL_SETS", "SET_TITLES", "TYPICAL_FIGURES", "evaluation_path", "typical_path", "write_report"]
