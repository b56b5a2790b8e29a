"""Error types and their exit codes (contract: 2 bad input, 1 failure inside the simulation)."""


class WarpfiberError(Exception):
    """Base class; ``exit_code`` is what the command line returns for it."""

    exit_code = 1


class BadInputError(WarpfiberError):
    """Bad input: a scene file, a ``--set`` override, an option or a file given to a command.

    The message is one paragraph naming the file, the key path and what is allowed.
    """

    exit_code = 2

    def __init__(self, message, file=None, key=None):
        self.file = file
        self.key = key
        self.message = message
        where = []
        if file:
            where.append(str(file))
        if key:
            where.append(f"[{key}]")
        prefix = ": ".join(where)
        super().__init__(f"{prefix}: {message}" if prefix else message)


class SimulationError(WarpfiberError):
    """A failure inside the simulation (NaN, interpenetration, capacity, a body escaping)."""

    exit_code = 1


class StaleListError(SimulationError):
    """A frame's contact list may have missed a contact (a bead outran its margin): the frame's
    result must not be used. The mat engine rewinds the frame and runs it again shorter."""


class NotAvailableError(WarpfiberError):
    """A capability whose implementation has not landed yet."""

    exit_code = 1
