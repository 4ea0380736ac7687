"""The transcriptions as classes: MultipleShooting and SingleShooting (transcriptions/base.py: the hooks)."""
from mdo.errors import InputError
from mdo.transcription.transcriptions.base import GRID_OPTIONS, Transcription
from mdo.transcription.transcriptions.multiple_shooting import MultipleShooting
from mdo.transcription.transcriptions.single_shooting import SingleShooting

_BY_NAME = {"multiple": MultipleShooting, "single": SingleShooting}


def as_transcription(value, key="transcription") -> Transcription:
    """A Transcription from a transcription object or its name ('multiple', 'single')."""
    if isinstance(value, Transcription):
        return value
    if isinstance(value, str) and value in _BY_NAME:
        return _BY_NAME[value]()
    raise InputError(f"transcription must be MultipleShooting(...), SingleShooting(...), 'multiple' or "
                     f"'single', got {value!r}", key=key)


__all__ = ["GRID_OPTIONS", "MultipleShooting", "SingleShooting", "Transcription", "as_transcription"]
