"""The task environments, one module each; `vihateleop_envs` registers them with Gymnasium."""
