"""The former name of :mod:`bvtheory.files` (atomic file writes), kept for old imports."""

from .files import NEW_FILE_MODE as NEW_FILE_MODE
from .files import atomic_write_json as atomic_write_json
from .files import atomic_write_text as atomic_write_text
from .files import current_umask as current_umask
