"""What the studies share: building controllers from their typed configs (``build``), the closed-loop evaluation
loop (``evaluation``), metrics, the paper's claims and the report, figures, the wandb study log, and per plant the
actor files, their training and their rollouts. A study (``esdrl.experiments``) imports from here and below; nothing
here imports a study."""
