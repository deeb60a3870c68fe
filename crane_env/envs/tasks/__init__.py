"""The task families, one module each (:class:`~crane_env.envs.tasks.base.Task` is what a task is;
:mod:`crane_env.envs.registry` registers them): :mod:`.slew`, :mod:`.slew_safe`,
:mod:`.pick_and_place`, :mod:`.single_drive` (luff, telescope, hoist)."""

from .base import Changes, Draws, Task, signed_change
from .pick_and_place import PickAndPlace
from .single_drive import Hoist, Luff, Telescope
from .slew import Slew
from .slew_safe import SlewSafe

__all__ = ["Changes", "Draws", "Hoist", "Luff", "PickAndPlace", "Slew", "SlewSafe", "Task", "Telescope",
           "signed_change"]
