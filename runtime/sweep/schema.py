"""Every field of a sweep file, in one declarative table (:mod:`armgen.derive.fields`): the sweep's validators
(:mod:`.file`, :mod:`.axes`) read from it the keys each table allows and requires and the range of each number; a
grid axis's fields are under ``grid[]``, a random axis's under ``random.axes[]``. The commented example of the
format is :mod:`.file`'s docstring."""

from __future__ import annotations

from armgen.derive.control import registry
from armgen.derive.fields import Field, FieldTable

SWEEP_FIELDS = FieldTable("sweep", (
    Field("name", "text", "free text", default=""),
    Field("description", "text", "free text", default=""),
    Field("study", "file", "the study swept: a study file beside the sweep file, or a shipped study's name"),
    Field("schemes", "list", "the schemes run at every point (default: the study's adaptive schemes)", default=None),
    Field("reference", "text", "the baseline scheme of ratio constraints and normalisation (\"\" for none), run "
          "once per distinct value of the axes that change it", default=registry.REFERENCE_SCHEME),
    Field("horizon", "number", "simulated time per run (default: the study's; the window is its last period)", "s",
          low=0.0, strict_low=True, default=None),
    Field("max_steps", "integer", "CVODES's step limit per run", low=1, default=100000),
    Field("batch", "integer", "runs per task and per result part file", low=1, default=1),
    Field("grid", "list", "the Cartesian axes, the sweep is their product", default=[]),
    Field("grid[].name", "text", "the axis: a design constant, a plant factor, disturbance or a measurement-model "
          "field (see the axes)"),
    Field("grid[].grid", "choice", "the spacing of from … to", choices=("linear", "log"), default="linear"),
    Field("grid[].from", "number", "the first value (with to and count, unless values)", default=None),
    Field("grid[].to", "number", "the last value", default=None),
    Field("grid[].count", "integer", "how many values", low=1, default=None),
    Field("grid[].values", "list", "the values, listed (instead of from/to/count; "
          "computation_delay: true, false)", default=None),
    Field("random", "table", "random samples, combined with every grid point", default=None),
    Field("random.method", "choice", "Latin hypercube or plain uniform sampling", choices=("lhs", "uniform"),
          default="lhs"),
    Field("random.count", "integer", "how many samples", low=1),
    Field("random.seed", "integer", "the samples' seed (the same seed gives the same points)", low=0, default=0),
    Field("random.axes", "list", "the sampled axes"),
    Field("random.axes[].name", "text", "the axis (grid-only axes excepted)"),
    Field("random.axes[].spread", "number", "a factor in [1 − spread, 1 + spread] (plant and disturbance axes)",
          low=0.0, strict_low=True, high=1.0, default=None),
    Field("random.axes[].from", "number", "the range's low end (instead of spread)", default=None),
    Field("random.axes[].to", "number", "the range's high end", default=None),
    Field("random.axes[].scale", "choice", "uniform or log-uniform between from and to", choices=("linear", "log"),
          default="linear"),
    Field("constraints", "table", "what the best point must meet", default={}),
    Field("constraints.peak_tau", "table", "peak |τ_j| bound, every joint and constrained scheme", default=None),
    Field("constraints.peak_tau.ratio", "number", "at most this many times the reference's", low=0.0,
          strict_low=True, default=None),
    Field("constraints.peak_tau.max", "number", "at most this", "N m", low=0.0, strict_low=True, default=None),
    Field("constraints.tv_tau", "table", "bound on τ's total variation over the window", default=None),
    Field("constraints.tv_tau.ratio", "number", "at most this many times the reference's", low=0.0,
          strict_low=True, default=None),
    Field("constraints.tv_tau.max", "number", "at most this", "N m", low=0.0, strict_low=True, default=None),
    Field("constraints.order", "list", "schemes whose E_p and E_v increase strictly along the list, every joint",
          default=None),
    Field("constraints.order_margin", "number", "each at least this fraction below the next", low=0.0, default=0.0),
    Field("constraints.min_reduction", "table", "per scheme, E_p(reference) / E_p(scheme) at least this, per joint",
          default=None),
    Field("constraints.schemes", "list", "the schemes the torque constraints apply to (default: every swept one)",
          default=None),
    Field("objective", "table", "what the best feasible point minimises", default={}),
    Field("objective.scheme", "text", "the scheme whose metric is minimised (default: the last swept)", default=None),
    Field("objective.metric", "choice", "the metric: the max over joints", choices=("Ep", "Ev"), default="Ep"),
    Field("objective.normalise", "flag", "divided by the reference's (default: true when there is a reference)",
          default=None),
))

#: The measurement-model axes of a sweep (grid axes only, sampled sweeps only): each value sets the study's
#: ``[sampling]`` field of the same name at the point (:class:`armgen.derive.study.Sampling`); every scheme's loop,
#: the reference's too, reads the same measurement. The grid axis's values are checked against these ranges.
MEASUREMENT_AXES = FieldTable("sweep measurement axis", (
    Field("encoder_counts", "integer", "sampling.encoder_counts at the point: q read to the nearest of this many "
          "counts per revolution; 0 is exact q (no encoder)", low=2, default=None),
    Field("computation_delay", "flag", "sampling.computation_delay at the point: τ_k applied one sample late",
          default=None),
    Field("velocity_cutoff", "number", "sampling.velocity_cutoff at the point (a study with velocity_estimator = "
          "\"butterworth\"), below the Nyquist frequency 1/(2H) at every sample time", "Hz", low=0.0,
          strict_low=True, default=None),
))
