"""The fault monitor's conclusion: evidence that must persist, and the one fault it latches.

:class:`Persistence` turns a rule's evidence into a conclusion once it has held without a
break for long enough; :class:`Verdict` latches the first fault concluded, except that an
unresolved stall concluded as ``drive_off`` may still be revised to the stuck brake it
suspected.
"""

import math

from .monitor_rules import B1_OFF, B1_ON, B2_OFF, B2_ON, DRIVE_OFF, DRIVE_STUCK, NONE

#: rounding allowance on times compared with window lengths [s]
_EPS = 1e-9
#: the codes a rule's evidence may name, in the order they are concluded when several persist
CODES = (B1_OFF, B2_OFF, B1_ON, B2_ON, DRIVE_OFF, DRIVE_STUCK)


class Verdict:
    """The fault concluded, when, why, and the codes an unresolved stall still suspects.

    Attributes
    ----------
    fault : int
        The fault code concluded (0: none).
    fault_time : float
        When it was concluded [s] (nan: not yet).
    evidence : str
        The measured quantities behind it.
    suspects : tuple
        Candidate codes of an unresolved stall.
    revisable : bool
        The fault is an unresolved stall's ``drive_off``: one of its suspects may replace it.
    """

    def __init__(self):
        self.fault = NONE
        self.fault_time = math.nan
        self.evidence = ""
        self.suspects = ()
        self.revisable = False

    @property
    def open(self):
        """Whether a (further) conclusion may still come: no fault yet, or a revisable one."""
        return self.fault == NONE or self.revisable

    def conclude(self, code, t, text, revisable=False):
        """Latch ``code``; after a revisable conclusion only one of its suspects may follow.

        Parameters
        ----------
        code : int
            Fault code.
        t : float
            Time [s].
        text : str
            The evidence.
        revisable : bool, optional
            Whether a later suspect may replace it (the suspects stay open).
        """
        if self.revisable and code not in self.suspects:
            return
        self.revisable = revisable
        self.fault = code
        self.fault_time = t
        self.evidence = text
        if not revisable:
            self.suspects = ()


class Persistence:
    """Each code's evidence must hold without a break before it is concluded.

    Parameters
    ----------
    params : MonitorParams
        ``persist`` (``lost_persist`` for the lost-drive rule's ``drive_off``).

    Attributes
    ----------
    since : dict
        Code -> time its unbroken evidence began [s].
    """

    def __init__(self, params):
        self.params = params
        self.since = {}

    def update(self, t, found, verdict):
        """Start, continue or break each code's evidence; conclude the first that has held.

        Parameters
        ----------
        t : float
            Time [s].
        found : dict
            This step's evidence (code -> text; ``"lost"`` marks the lost-drive rule's).
        verdict : Verdict
            Where the conclusion goes.
        """
        p, since = self.params, self.since
        if not since and not found:
            return                      # (nothing held, nothing new: the common step)
        for code in CODES:
            if code in found:
                start = since.setdefault(code, t)
                need = p.lost_persist if code == DRIVE_OFF and "lost" in found else p.persist
                if t - start >= need - _EPS:
                    verdict.conclude(code, t, found[code])
                    return
            else:
                since.pop(code, None)
