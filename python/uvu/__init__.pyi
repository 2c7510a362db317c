from ._uvu import Error as Error
from ._uvu import Motion as Motion
from ._uvu import clean as clean
from ._uvu import passes as passes
from ._uvu import read as read
from ._uvu import takes as takes
from .dataset import Dataset as Dataset
from .dataset import collate as collate
