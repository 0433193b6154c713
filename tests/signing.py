"""A model made in a test with SB3's constructor, signed as ``fwexp train`` signs its own: the task
it flies and the architecture its network is rebuilt from (fwexp.controllers.trained)."""
from fwexp.controllers.trained import TASK_ATTR, task_signature
from fwexp.controllers.trained import SB3_MLP_POLICY, architecture


def sign(model, env, learner: str = "ppo", task: bool = True, **policy):
    """Set ``model``'s trained signature for ``env`` (without ``task``: its architecture alone, as a
    zip that says nothing of its task); ``policy`` overrides SB3's MlpPolicy defaults."""
    setattr(model, TASK_ATTR, {**(task_signature(env) if task else {}),
                               **architecture({**SB3_MLP_POLICY, **policy}, learner)})
    return model
