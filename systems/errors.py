"""The toolkit's exception types.

Each error that reports bad input is also the matching built-in type (a
``DimensionError`` is a ``ValueError``), so callers that catch the built-in
keep working.
"""

from __future__ import annotations


class ToolkitError(Exception):
    """Base class of every error this toolkit raises on purpose."""


class DimensionError(ToolkitError, ValueError):
    """An array has the wrong shape or length."""


class ParameterError(ToolkitError, ValueError):
    """A parameter is unknown, or its value is outside its admissible range."""


class NotAnEquilibriumError(ToolkitError, ValueError):
    """A point (x, u) asked to be an equilibrium has f(x, u) != 0."""

    def __init__(self, message: str, residual):
        super().__init__(message)
        self.residual = residual


class MatrixConditionError(ToolkitError, ValueError):
    """A weight matrix is not symmetric, or not (semi)definite as required."""


class SolverFailedError(ToolkitError, RuntimeError):
    """A numerical solver did not succeed; carries its status and what was violated."""

    def __init__(self, message: str, status: str = "", violated: tuple[str, ...] = ()):
        super().__init__(message)
        self.status = status
        self.violated = tuple(violated)


class MemoryLimitError(ToolkitError, MemoryError):
    """A problem would need more memory than allowed; raised before allocating."""

    def __init__(self, message: str, required_bytes: int, limit_bytes: int):
        super().__init__(message)
        self.required_bytes = int(required_bytes)
        self.limit_bytes = int(limit_bytes)


class OutsideDomainError(ToolkitError, ValueError):
    """A state lies outside the domain where a controller or grid is defined."""


class StudyCheckError(ToolkitError, RuntimeError):
    """A study's own check failed (a reference missed its goal, a success rate fell short...)."""


class UnobservableError(ToolkitError, ValueError):
    """A measurement model cannot reconstruct the state: (A, C) fails the observability rank
    test at the goal or along the reference (systems/estimation/observability.py).

    ``where`` says where ("goal" or "reference") and ``rank`` the rank found (n is needed).
    """

    def __init__(self, message: str, where: str = "", rank: int = -1):
        super().__init__(message)
        self.where = where
        self.rank = rank


class ParameterTypeError(ParameterError, TypeError):
    """A parameter has the wrong type (a string where a number is expected, ...)."""


class FileFormatError(ToolkitError, ValueError):
    """A saved file is unreadable, of another kind or version, or holds an invalid field.

    ``path`` names the file and ``field`` the offending entry ("" for the file as a whole).
    """

    def __init__(self, message: str, path: str = "", field: str = ""):
        super().__init__(message)
        self.path = str(path)
        self.field = str(field)


class IdentityMismatchError(ToolkitError, ValueError):
    """A saved result is bound to another plant (or grid, or problem) than it was made for.

    ``differences`` lists the identity fields that differ.
    """

    def __init__(self, message: str, differences: tuple[str, ...] = ()):
        super().__init__(message)
        self.differences = tuple(differences)


class PlantConversionError(ToolkitError, ValueError):
    """A model or Drake system cannot become a Plant (no symbolic form, floating base, ...).

    ``source`` names the system or model that failed.
    """

    def __init__(self, message: str, source: str = ""):
        super().__init__(message)
        self.source = str(source)


class ModelElementError(PlantConversionError):
    """A model file or MultibodyPlant has an element the toolkit cannot turn into a plant.

    ``element`` names it (a joint, a body, a URL, the file), ``source`` the model.
    """

    def __init__(self, message: str, source: str = "", element: str = ""):
        super().__init__(message, source)
        self.element = str(element)


class ExpressionSizeError(PlantConversionError):
    """A plant's symbolic expressions are too large for the symbolic route's stages.

    ``nodes`` is their measured size (distinct expression nodes), ``limit`` the largest
    size the symbolic route accepts.
    """

    def __init__(self, message: str, source: str = "", nodes: int = 0, limit: int = 0):
        super().__init__(message, source)
        self.nodes = int(nodes)
        self.limit = int(limit)


class SymbolicFormError(ToolkitError, TypeError):
    """A step needs a plant's symbolic Expressions, and the plant is on the numeric route.

    A numeric-route plant (``Plant.from_multibody(..., route="numeric")``) is evaluated
    by Drake in double and AutoDiffXd; it has no Expressions to differentiate or bound.
    """


class UnsupportedExpressionError(ToolkitError, ValueError):
    """A symbolic expression uses an operation that a step cannot handle (e.g. if_then_else).

    ``subexpression`` is the offending part, printed with the plant's variable names.
    """

    def __init__(self, message: str, subexpression: str = ""):
        super().__init__(message)
        self.subexpression = str(subexpression)


class GrowthBoundError(ToolkitError, ValueError):
    """The growth bound L(u) of eq. (4.1.16) cannot be derived over the given boxes.

    ``entry`` is the Jacobian entry (i, j) (0-based, D_j f_i) and ``subexpression`` the
    part of it that failed (a division by an interval containing 0, an unsupported
    function, ...), printed with the plant's variable names.
    """

    def __init__(self, message: str, entry: tuple[int, int] | None = None,
                 subexpression: str = ""):
        super().__init__(message)
        self.entry = entry
        self.subexpression = str(subexpression)


class ClosedLoopBuildError(ToolkitError, RuntimeError):
    """A closed-loop factory's ``build()`` raised (or returned no closed loop).

    The Monte-Carlo runner raises it at once, naming the factory, instead of
    starting worker processes that would all fail the same way.
    """


class ExecutorStartError(ToolkitError, RuntimeError):
    """The executor chosen by ``ExecutorOptions`` could not start (systems/executors.py).

    E.g. no Dask scheduler answers at the given address, the cluster has no
    worker within the timeout, or the ``distributed`` package is not installed.
    The message names the option, the value and the fix.
    """


class VisualizerStartError(ToolkitError, RuntimeError):
    """Meshcat could not start for an animation (diagrams/animation.py), e.g. no free port in
    7000-7099 on localhost. The message names the cause and the fix."""


class MonteCarloInterrupted(KeyboardInterrupt):
    """Ctrl-C (SIGINT) stopped a Monte-Carlo batch; its workers are already stopped.

    A ``KeyboardInterrupt``, so ``except KeyboardInterrupt`` still catches it and
    ``except Exception`` does not. ``partial`` is the MonteCarloResult of the
    samples finished before the interrupt (the others are error records with
    stage "interrupted"), or None if none had finished.
    """

    def __init__(self, message: str, partial=None):
        super().__init__(message)
        self.partial = partial


class FailedReferenceError(ToolkitError, ValueError):
    """A design was handed a reference whose quality is "failed" (systems/trajopt/quality.py).

    The message says why (the replay error against its tolerance, the solver's exit) and
    what to try; ``quality_detail`` is the reference's own reasons. Pass
    ``allow_failed_reference=True`` to the design to use it anyway (a study of failure).
    """

    def __init__(self, message: str, quality_detail: str = ""):
        super().__init__(message)
        self.quality_detail = str(quality_detail)


class ReferenceQualityWarning(UserWarning):
    """A design runs along a reference whose quality is only "acceptable" (or "failed",
    allowed explicitly): the reference may not be what the plant does under u_ref."""
