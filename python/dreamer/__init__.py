"""The multimodal Dreamer agent, its sibling variants, training, evaluation and analysis.

Everything here needs the `train` extra (`pip install 'racesim[train]'`); the check below only
looks the modules up, it imports none of them (torch must be imported after the threading
environment is set, see dreamer/train.py).
"""

from racesim._extras import require_installed

require_installed(
    ("torch", "tqdm", "tensorboard", "matplotlib", "sklearn", "PIL"), "train", "dreamer"
)
