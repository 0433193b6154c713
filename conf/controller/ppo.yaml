# A trained stable-baselines3 PPO model as the controller (fwexp.controllers.policy.PolicyController).
# Plain data, no _target_: fwexp.controllers.build_controller dispatches on `type`.
#   python -m fwexp evaluate controller=ppo controller.checkpoint=outputs/train/.../checkpoints/best_model.zip
type: ppo
file: null                    # a YAML merged over these keys, e.g. best_pid.yaml from `fwexp tune`
checkpoint: null      # path of the model zip (PPO.save); required. Its observation/action shapes must match the env's
deterministic: true   # fly the policy's mean action (true) or sample from it (false)
