"""Generic Quantitative Feedback Theory (QFT) toolkit for uncertain SISO plant families.

Every workflow name is here, built from the modules' ``__all__`` (as python-control builds
``control``):

====================  =====================================================================
module                concept
====================  =====================================================================
``validation``        argument checks, weight magnitudes, nominal-plant values
``interval``          interval transfer functions (exact value sets)
``templates``         templates: value sets of a plant family at chosen frequencies
``specs``             the one spec model (closed-loop, tracking, general, step) and tolerance models
``horowitz``          Horowitz bounds on the nominal open loop (:func:`bounds`, :func:`bound`)
``element_base``      the :class:`Element` interface every controller element implements
``elements``          controller elements (gain, poles, zeros, lead-lag, notch, ...)
``controller``        the factored :class:`Controller` (a python-control citizen)
``realisation``       well-scaled state-space realisations
``families``          state-space plant families, closed-loop families, frequency responses
``delay``             plant families with transport delays, Pade approximants
``stability``         closed-loop stability of a family or a nominal plant
``bound_table``       the bounds as one array table (the loop shaper's margins)
``merit``             the loop shaper's vectorised merit and stability barrier
``shaping_problem``   the loop shaper's problem: cost of feedback, gain scan, stability tests
``lp_cut``            the loop shaper's LP first cut
``shaping_verdict``   the loop shaper's verified result (:class:`LoopShapeResult`)
``loopshape``         automatic loop shaping (:func:`shape_loop`)
``iteration``         shape, check densely, add failing frequencies, reshape
``prefilter``         automatic prefilter design
``simulation``        batched time simulation and step metrics
``checks``            dense checks of a finished design (:func:`check_design`)
``enclosures``        outward-rounded interval, rectangle and polar-sector enclosures
``certify``           certified verification over a parameter box (:func:`certify_specs`)
``hardware_specs``    specs from hardware limits: noise effort, unmodelled dynamics
``cancellation``      the rule against cancelling lightly damped plant poles
``nichols_chart``     Nichols axes, M-contours, the critical point, label placement
``nichols_plots``     templates, bounds, loops and the design chart on a Nichols chart
``family_plots``      time responses and frequency checks of a family as envelopes
``plots``             the three plot modules under their former name
``shaping_page``      the interactive loop-shaping page (HTML text; ``trilayer shape``)
``gallery``           textbook QFT problems, solved and verified by brute force
====================  =====================================================================

Flow: templates -> specs -> bounds -> shape_loop (iterate_loop_shaping) -> design_prefilter ->
check_design / simulate_family -> plots.
"""

from .validation import *  # noqa: F401,F403
from .interval import *  # noqa: F401,F403
from .templates import *  # noqa: F401,F403
from .specs import *  # noqa: F401,F403
from .horowitz import *  # noqa: F401,F403
from .element_base import *  # noqa: F401,F403
from .elements import *  # noqa: F401,F403
from .controller import *  # noqa: F401,F403
from .realisation import *  # noqa: F401,F403
from .families import *  # noqa: F401,F403
from .delay import *  # noqa: F401,F403
from .stability import *  # noqa: F401,F403
from .bound_table import *  # noqa: F401,F403
from .merit import *  # noqa: F401,F403
from .shaping_problem import *  # noqa: F401,F403
from .lp_cut import *  # noqa: F401,F403
from .shaping_verdict import *  # noqa: F401,F403
from .loopshape import *  # noqa: F401,F403
from .iteration import *  # noqa: F401,F403
from .prefilter import *  # noqa: F401,F403
from .simulation import *  # noqa: F401,F403
from .checks import *  # noqa: F401,F403
from .enclosures import *  # noqa: F401,F403
from .certify import *  # noqa: F401,F403
from .hardware_specs import *  # noqa: F401,F403
from .cancellation import *  # noqa: F401,F403
from .nichols_chart import *  # noqa: F401,F403
from .nichols_plots import *  # noqa: F401,F403
from .family_plots import *  # noqa: F401,F403
from .shaping_page import *  # noqa: F401,F403
from .gallery import *  # noqa: F401,F403
from . import (bound_table, cancellation, certify, checks, controller, delay, element_base, elements, enclosures,
               families, family_plots, gallery, hardware_specs, horowitz, interval, iteration, loopshape,
               lp_cut, merit, nichols_chart, nichols_plots, plots, prefilter, realisation, shaping_page,
               shaping_problem, shaping_verdict, simulation, specs, stability, templates, validation)

#: The submodules, in workflow order.
MODULES = (validation, interval, templates, specs, horowitz, element_base, elements, controller, realisation, families, delay,
           stability, bound_table, merit, shaping_problem, lp_cut, shaping_verdict, loopshape, iteration,
           prefilter, simulation, checks, hardware_specs, cancellation, enclosures, certify, nichols_chart,
           nichols_plots, family_plots, plots, shaping_page, gallery)

__all__ = [name for module in MODULES for name in module.__all__]
