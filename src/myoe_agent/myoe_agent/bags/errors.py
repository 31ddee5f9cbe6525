"""The one error a bag raises when it cannot be written, read or converted."""


class BagError(ValueError):
    """A bag is unreadable or does not hold what the converter needs; the message names the
    problem (topic, episode, step) so the user can fix the recording."""
