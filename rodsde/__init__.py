import importlib.metadata

from ._analysis import (
    exponential_rate as exponential_rate,
    first_crossing as first_crossing,
    growth_window as growth_window,
    level_means as level_means,
    linear_fit as linear_fit,
    LinearFit as LinearFit,
    parabola_fit as parabola_fit,
    ParabolaFit as ParabolaFit,
    running_mean as running_mean,
)
from ._animate import animate as animate, ffmpeg_executable as ffmpeg_executable, Movie as Movie
from ._axial import axial_rotation as axial_rotation, turn_about_axis as turn_about_axis
from ._base import (
    AbstractBase as AbstractBase,
    AbstractHeldBase as AbstractHeldBase,
    AxialBase as AxialBase,
    ClampedBase as ClampedBase,
    FreeBase as FreeBase,
)
from ._bifurcation import (
    bifurcation_diagram as bifurcation_diagram,
    BifurcationDiagram as BifurcationDiagram,
    hopf_branch as hopf_branch,
    HopfDirection as HopfDirection,
)
from ._branch_parameters import (
    AbstractParameter as AbstractParameter,
    DriveFrequency as DriveFrequency,
    ExternalForce as ExternalForce,
    PersistenceRatio as PersistenceRatio,
    TwistRatio as TwistRatio,
)
from ._brownian import StepBrownianPath as StepBrownianPath
from ._compilation_cache import compilation_cache_dir as compilation_cache_dir
from ._continuation import (
    BifurcationPoint as BifurcationPoint,
    Branch as Branch,
    continuation as continuation,
)
from ._convergence import (
    convergence as convergence,
    log_slope as log_slope,
    thermal_endpoints as thermal_endpoints,
    WEAK_OBSERVABLES as WEAK_OBSERVABLES,
)
from ._diagram import (
    diagram_dataset as diagram_dataset,
    diagram_summary as diagram_summary,
    plot_diagram as plot_diagram,
)
from ._diffusion import (
    diffusion as diffusion,
    ito_drift as ito_drift,
    noise_to_state as noise_to_state,
)
from ._drive import (
    AbstractDrive as AbstractDrive,
    change_drive as change_drive,
    ConstantDrive as ConstantDrive,
    step_ramp as step_ramp,
    StepDrive as StepDrive,
)
from ._efficiency import (
    efficiency as efficiency,
    efficiency_fit as efficiency_fit,
    EfficiencyFit as EfficiencyFit,
    force_response as force_response,
    ForceResponse as ForceResponse,
    propulsion_mobilities as propulsion_mobilities,
)
from ._energy import (
    elastic_energy as elastic_energy,
    ElasticEnergy as ElasticEnergy,
    Strains as Strains,
    strains as strains,
    twist_density as twist_density,
)
from ._ensemble import (
    FoldStop as FoldStop,
    Member as Member,
    MemberRun as MemberRun,
    run_ensemble as run_ensemble,
)
from ._equilibrium import (
    clamped_chain_statistics as clamped_chain_statistics,
    stationary_covariance as stationary_covariance,
)
from ._esdirk import ChordKvaerno5 as ChordKvaerno5
from ._export import export_trajectory as export_trajectory
from ._follow import (
    Chunk as Chunk,
    collect as collect,
    follow as follow,
    frame_rate as frame_rate,
    StopRule as StopRule,
    Trajectory as Trajectory,
)
from ._frames import (
    AbstractFrame as AbstractFrame,
    curvature_binormals as curvature_binormals,
    LabFrame as LabFrame,
    material_frames as material_frames,
    parallel_transport as parallel_transport,
    tangents as tangents,
    TransportFrame as TransportFrame,
)
from ._grid import Grid as Grid
from ._io import open_results as open_results, ResultsFile as ResultsFile
from ._jacobian import force_jacobian as force_jacobian, stiff_jacobian as stiff_jacobian
from ._layout import StateLayout as StateLayout
from ._mechanics import kinematic_twist as kinematic_twist, twist_rates as twist_rates
from ._memory import check_memory as check_memory
from ._mobility import (
    AbstractMobility as AbstractMobility,
    FreeDraining as FreeDraining,
    rotne_prager as rotne_prager,
    RotnePrager as RotnePrager,
)
from ._noise import (
    AbstractNoiseMethod as AbstractNoiseMethod,
    CholeskyNoise as CholeskyNoise,
    lanczos_sqrt as lanczos_sqrt,
    LanczosNoise as LanczosNoise,
)
from ._observables import (
    base_velocity as base_velocity,
    crankshaft_frequency as crankshaft_frequency,
    end_radius as end_radius,
    helicity as helicity,
    Observables as Observables,
    observables as observables,
)
from ._parameters import RunParameters as RunParameters
from ._plot import plot_run as plot_run
from ._protocol import (
    AbstractProtocol as AbstractProtocol,
    Ladder as Ladder,
    Output as Output,
    RunToStop as RunToStop,
    ThermalHold as ThermalHold,
)
from ._protocol_growth import GrowthRun as GrowthRun
from ._protocol_ramp import ThermalRamp as ThermalRamp
from ._protocol_steady import AbstractCarriedProtocol as AbstractCarriedProtocol, Steady as Steady
from ._provenance import provenance as provenance, save_json as save_json
from ._ramp import (
    fold_unfold as fold_unfold,
    hysteresis_branches as hysteresis_branches,
    hysteresis_levels as hysteresis_levels,
    hysteresis_loop as hysteresis_loop,
    Ramp as Ramp,
    ramp_levels as ramp_levels,
    ramp_statistics as ramp_statistics,
    ramp_transition as ramp_transition,
    RampRun as RampRun,
    run_ramps as run_ramps,
    transition_statistics as transition_statistics,
)
from ._relative_equilibrium import (
    co_rotating_spectrum as co_rotating_spectrum,
    relative_equilibrium as relative_equilibrium,
    RelativeEquilibrium as RelativeEquilibrium,
)
from ._resample import resample_state as resample_state
from ._rod import Rod as Rod
from ._run import (
    choose_thermal_step as choose_thermal_step,
    ChunkReport as ChunkReport,
    displacement_substeps as displacement_substeps,
    RunConfig as RunConfig,
    simulate as simulate,
    step_report as step_report,
    thermal_displacement as thermal_displacement,
    ThermalStep as ThermalStep,
    twist_step_limit as twist_step_limit,
)
from ._separatrix import Separatrix as Separatrix, separatrix as separatrix
from ._shapes import (
    arc as arc,
    from_configuration as from_configuration,
    straight as straight,
    twirling_profile as twirling_profile,
    twirling_state as twirling_state,
)
from ._solve import (
    jacobian_interval as jacobian_interval,
    max_stable_step as max_stable_step,
    Solution as Solution,
    solve_deterministic as solve_deterministic,
    solve_thermal as solve_thermal,
    spectral_radius as spectral_radius,
)
from ._solvers import (
    GeometricEulerMaruyama as GeometricEulerMaruyama,
    JACOBIAN_EVERY as JACOBIAN_EVERY,
    LinearlyImplicitEulerMaruyama as LinearlyImplicitEulerMaruyama,
    thermal_solver as thermal_solver,
)
from ._stability import (
    critical_frequency as critical_frequency,
    critical_frequency_value as critical_frequency_value,
    CriticalPoint as CriticalPoint,
    growth_rate as growth_rate,
    leading_eigenvalue as leading_eigenvalue,
    spectrum as spectrum,
    stability_jacobian as stability_jacobian,
    twirling_fixed_point as twirling_fixed_point,
)
from ._states import (
    classify as classify,
    FOLD_EXTENSION as FOLD_EXTENSION,
    is_folded as is_folded,
    is_straight as is_straight,
    OVERWHIRLING as OVERWHIRLING,
    STRAIGHT_EXTENSION as STRAIGHT_EXTENSION,
    STRAIGHT_RADIUS as STRAIGHT_RADIUS,
    TRANSIENT as TRANSIENT,
    TWIRLING as TWIRLING,
)
from ._statistics import (
    block_average as block_average,
    blocking_curve as blocking_curve,
    mser_truncation as mser_truncation,
    seed_mean as seed_mean,
    steady_state_average as steady_state_average,
)
from ._steady import (
    continue_branch as continue_branch,
    onset_summary as onset_summary,
    run_until_folded as run_until_folded,
    steady_point as steady_point,
    SteadyRun as SteadyRun,
    sweep as sweep,
)
from ._stiff_operator import StiffOperator as StiffOperator
from ._store import open_sweep as open_sweep, SweepStore as SweepStore
from ._sweep import (
    load_spec as load_spec,
    run_sweep as run_sweep,
    run_sweeps as run_sweeps,
    SweepProgress as SweepProgress,
    SweepSpec as SweepSpec,
)
from ._terms import (
    AbstractRodDrift as AbstractRodDrift,
    AbstractStiffTerm as AbstractStiffTerm,
    RodDrift as RodDrift,
    RodNoise as RodNoise,
)
from ._twirling import axial_mobility as axial_mobility, twirling_torque as twirling_torque
from ._units import (
    critical_frequency_theory as critical_frequency_theory,
    PhysicalParameters as PhysicalParameters,
    ReducedParameters as ReducedParameters,
)
from ._view import render_frame as render_frame, view_basis as view_basis


__version__ = importlib.metadata.version("rodsde")
