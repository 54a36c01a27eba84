"""Robot and scene descriptions and grasp data (installed as ``drake_dmp.models``).

``package.xml`` names this directory ``package://drake_dmp/...`` for Drake's parsers.
"""

from pathlib import Path

#: Directory of the installed model data.
DIRECTORY = Path(__file__).parent
