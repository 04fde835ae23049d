"""Networks, rollout collection, GAE and the PPO update, shared by the student and the PPO teacher."""
