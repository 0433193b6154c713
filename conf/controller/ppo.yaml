# A trained stable-baselines3 PPO model as the controller (fwexp.controllers.policy.PolicyController).
# Plain data, no _target_: fwexp.controllers.build_controller dispatches on `type`.
#   python -m fwexp evaluate controller=ppo controller.checkpoint=PATH/model.zip   (a PPO.save zip)
type: ppo
file: null                    # a YAML of these keys merged over them (e.g. a checkpoint and its settings)
checkpoint: null      # path of the model zip (PPO.save); required. Its observation/action shapes must match the env's
deterministic: true   # fly the policy's mean action (true) or sample from it (false)
actor: numpy          # numpy: the deterministic actor in numpy (fast, same actions to 1e-5) | sb3: SB3's predict
vecnormalize: null    # observation statistics of training (train writes vecnormalize.json beside the model); null: none
trust_pickle: false   # true: a zip whose network is not described as data (trained before fwexp wrote it), or a
                      #   vecnormalize.pkl, is read by SB3's loader, which unpickles: a crafted file runs its author's
                      #   code. Only for files you made or trust (docs/EXPORT.md, "What is safe to load")
