"""The figures of a plan as a dict that prints as the sentence `fps plan` prints."""

from __future__ import annotations


class PlanSummary(dict):
    """`Plan.summary()`: a plain dict of the figures (keys as `fps plan --json` names them)
    whose `str` is one readable sentence.

    `conflicts` counts the targets dropped to resolve conflicts; `Targets.check()` counts
    every FPU in a conflict, including those that keep their target once another FPU of
    their group is dropped, so it can be larger.
    """

    def __str__(self) -> str:
        s = self
        pairs = (
            f"; XSWITCH pairs both on target {s['pairs_reached']} of {s['pairs']}"
            if s.get("pairs")
            else ""
        )
        verdict = "verified" if s.get("verified") else "FAILED verification"
        return (
            f"{s['planner']}: {s['reached']} of {s['planned']} planned FPUs on target "
            f"({s['targets']} targets: {s['conflicts']} dropped in conflict, "
            f"{s['beyond_reach']} beyond reach){pairs}; {s['segments']} segments, "
            f"{verdict}; planning {s['planning_s']:.2f} s, verification "
            f"{s['verification_s']:.2f} s"
        )
