"""How many gradient updates a PrefVeC training step makes: plain Python, no Ray.

A training step owes ``updates_per_episode`` updates per collected episode (or
``updates_per_env_step`` per sampled step). Before learning starts, those owed updates either
lapse or, with catch-up, are kept as credit and made up later at no more than twice the normal
rate. The published code also makes up what it owes, at most 20 updates per episode against its
usual 10 (``utils/wrapper.py``, ``ModelTrainer.apply_batch_update``). Fractions of an update carry
over, so fractional rates such as 0.5 per env step add up.
"""

from __future__ import annotations

from typing import Tuple


def updates_to_make(
    owed: float, can_learn: bool, credit: float, allowance: float, catch_up: bool
) -> Tuple[int, float, float]:
    """The updates to make now, and the credit and allowance that carry over.

    Args:
        owed: updates owed for what this training step sampled.
        can_learn: whether learning has started (the replay buffer holds enough transitions).
        credit: updates owed and not yet made, carried over from earlier steps.
        allowance: the fraction of an update that the rate limit carried over.
        catch_up: keep what is owed while learning waits, and make it up at up to twice the rate.

    Returns:
        ``(updates, credit, allowance)``: whole updates to make now, then the new carry-overs.
    """
    if can_learn or catch_up:
        credit += owed
    if not can_learn:
        return 0, credit, allowance
    # Without catch-up there is nothing to make up: the rate limit is the credit itself.
    allowance = allowance + 2.0 * owed if catch_up else credit
    updates = int(min(credit, allowance))
    return updates, credit - updates, (allowance - updates) % 1.0
