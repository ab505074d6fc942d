"""Generic Quantitative Feedback Theory (QFT) toolkit for uncertain SISO plant families.

Every workflow name is here, built from the modules' ``__all__`` (as python-control builds
``control``):

======================  ===============================================================================
module                  concept
======================  ===============================================================================
``validation``          argument checks, weight magnitudes, nominal-plant values
``interval``            interval transfer functions (exact value sets)
``boundaries``          ordered boundaries of point clouds on the Nichols plane
``templates``           templates: value sets of a plant family at chosen frequencies
``spec_base``           the spec kinds and formulas, band and weight of every spec
``specs``               the closed-loop magnitude specs
``general_specs``       general specs ``|(A + B L)/(C + D L)| <= W`` (tracking error, reference effort)
``tracking_specs``      the tracking spec, step specs and their tolerance models
``interval_sets``       magnitude-interval sets per phase (complement of a union, intersection)
``bound_checks``        argument checks of the bound computations
``bound_type``          the :class:`Bound` type (allowed open-loop magnitudes per phase)
``general_bounds``      bounds of the general form ``|(A + B L)/(C + D L)| <= W``, disk uncertainty
``closed_loop_bounds``  closed-form bounds of the closed-loop magnitude specs
``tracking_bounds``     tracking bounds (extreme pairs), enclosure bounds
``horowitz``            Horowitz bounds on the nominal open loop (:func:`bounds`, :func:`bound`)
``element_base``        the :class:`Element` interface every controller element implements
``elements``            controller elements (gain, poles, zeros, lead-lag, notch, ...)
``controller``          the factored :class:`Controller` (a python-control citizen)
``realisation``         well-scaled state-space realisations
``family_evaluator``    batched frequency responses of a state-space family
``plant_families``      state-space plant families (batch axes last)
``families``            closed-loop families of a plant family, closed-loop magnitudes
``delay``               plant families with transport delays, Pade approximants
``stability``           closed-loop stability of a family or a nominal plant
``bound_table``         the bounds as one array table (the loop shaper's margins)
``merit``               the loop shaper's vectorised merit and stability barrier
``barrier_grid``        the frequencies the barrier's Nyquist count is sampled on
``shaping_problem``     the loop shaper's problem: cost of feedback, gain scan, stability tests
``lp_cut``              the loop shaper's LP first cut
``shaping_verdict``     the loop shaper's verified result (:class:`LoopShapeResult`)
``loopshape``           automatic loop shaping (:func:`shape_loop`)
``iteration``           shape, check densely, add failing frequencies, reshape
``prefilter``           automatic prefilter design
``discretisation``      batched matrix exponentials, exact discretisation
``time_signals``        time grids, exogenous signals, the FamilyTimeResponse result
``simulation``          batched time simulation of closed-loop families
``time_metrics``        step-response metrics and envelopes, peak values of responses
``delay_simulation``    time simulation of delay families (a delay line on the samples)
``frequency_checks``    dense frequency-domain checks of a design (:func:`check_frequency_specs`)
``design_check``        the result of a design check, its report rows and JSON form
``checks``              dense checks of a finished design (:func:`check_design`)
``real_intervals``      outward-rounded real intervals, rigorous cos/sin ranges
``enclosures``          outward-rounded rectangle and polar-sector enclosures, closed-loop suprema
``box_plants``          uncertain plant families over a parameter box (:class:`BoxPlant`)
``certify``             certified verification over a parameter box (:func:`certify_specs`)
``hardware_specs``      specs from hardware limits: noise effort, unmodelled dynamics
``cancellation``        the rule against cancelling lightly damped plant poles
``nichols_chart``       Nichols axes, M-contours, the critical point, label placement
``nichols_plots``       templates, bounds, loops and the design chart on a Nichols chart
``family_plots``        time responses and frequency checks of a family as envelopes
``plots``               the three plot modules under their former name
``shaping_page``        the interactive loop-shaping page (HTML text; ``trilayer shape``)
``gallery``             textbook QFT problems, solved and verified by brute force
======================  ===============================================================================

Flow: templates -> specs -> bounds -> shape_loop (iterate_loop_shaping) -> design_prefilter ->
check_design / simulate_family -> plots.
"""

from .validation import *  # noqa: F401,F403
from .interval import *  # noqa: F401,F403
from .boundaries import *  # noqa: F401,F403
from .templates import *  # noqa: F401,F403
from .spec_base import *  # noqa: F401,F403
from .specs import *  # noqa: F401,F403
from .general_specs import *  # noqa: F401,F403
from .tracking_specs import *  # noqa: F401,F403
from .interval_sets import *  # noqa: F401,F403
from .bound_checks import *  # noqa: F401,F403
from .bound_type import *  # noqa: F401,F403
from .general_bounds import *  # noqa: F401,F403
from .closed_loop_bounds import *  # noqa: F401,F403
from .tracking_bounds import *  # noqa: F401,F403
from .horowitz import *  # noqa: F401,F403
from .element_base import *  # noqa: F401,F403
from .elements import *  # noqa: F401,F403
from .controller import *  # noqa: F401,F403
from .realisation import *  # noqa: F401,F403
from .family_evaluator import *  # noqa: F401,F403
from .plant_families import *  # noqa: F401,F403
from .families import *  # noqa: F401,F403
from .delay import *  # noqa: F401,F403
from .stability import *  # noqa: F401,F403
from .bound_table import *  # noqa: F401,F403
from .merit import *  # noqa: F401,F403
from .barrier_grid import *  # noqa: F401,F403
from .shaping_problem import *  # noqa: F401,F403
from .lp_cut import *  # noqa: F401,F403
from .shaping_verdict import *  # noqa: F401,F403
from .loopshape import *  # noqa: F401,F403
from .iteration import *  # noqa: F401,F403
from .prefilter import *  # noqa: F401,F403
from .discretisation import *  # noqa: F401,F403
from .time_signals import *  # noqa: F401,F403
from .simulation import *  # noqa: F401,F403
from .time_metrics import *  # noqa: F401,F403
from .delay_simulation import *  # noqa: F401,F403
from .frequency_checks import *  # noqa: F401,F403
from .design_check import *  # noqa: F401,F403
from .checks import *  # noqa: F401,F403
from .real_intervals import *  # noqa: F401,F403
from .enclosures import *  # noqa: F401,F403
from .box_plants import *  # noqa: F401,F403
from .certify import *  # noqa: F401,F403
from .hardware_specs import *  # noqa: F401,F403
from .cancellation import *  # noqa: F401,F403
from .nichols_chart import *  # noqa: F401,F403
from .nichols_plots import *  # noqa: F401,F403
from .family_plots import *  # noqa: F401,F403
from .shaping_page import *  # noqa: F401,F403
from .gallery import *  # noqa: F401,F403
from . import (barrier_grid, bound_checks, bound_table, bound_type, boundaries, box_plants, cancellation, certify,
               checks, closed_loop_bounds, controller, delay, delay_simulation, design_check,
               discretisation, element_base, elements, enclosures, families, family_evaluator,
               family_plots, frequency_checks, gallery, general_bounds, general_specs, hardware_specs,
               horowitz, interval, interval_sets, iteration, loopshape, lp_cut, merit, nichols_chart,
               nichols_plots, plant_families, plots, prefilter, real_intervals, realisation,
               shaping_page, shaping_problem, shaping_verdict, simulation, spec_base, specs, stability,
               templates, time_metrics, time_signals, tracking_bounds, tracking_specs, validation)

#: The submodules, in workflow order.
MODULES = (validation, interval, boundaries, templates, spec_base, specs, general_specs, tracking_specs,
           interval_sets, bound_checks, bound_type, general_bounds, closed_loop_bounds, tracking_bounds,
           horowitz, element_base, elements, controller, realisation, family_evaluator, plant_families,
           families, delay, stability, bound_table, merit, barrier_grid, shaping_problem, lp_cut, shaping_verdict,
           loopshape, iteration, prefilter, discretisation, time_signals, simulation, time_metrics,
           delay_simulation, frequency_checks, design_check, checks, real_intervals, enclosures, box_plants,
           certify, hardware_specs, cancellation, nichols_chart, nichols_plots, family_plots, plots,
           shaping_page, gallery)

__all__ = [name for module in MODULES for name in module.__all__]
