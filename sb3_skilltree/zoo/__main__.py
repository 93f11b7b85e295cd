"""``python -m sb3_skilltree.zoo train|enjoy|record_video ...``"""

import sys

from sb3_skilltree.zoo.cli import main

sys.exit(main())
