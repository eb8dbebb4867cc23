"""Training and fine-tuning PIG-Nav models on GNM-layout navigation datasets (torch only)."""

from .dataset import NavDataset, Trajectory, load_trajectories, read_traj_data, sample_targets
from .losses import loss_terms, pignav_loss, pose_distance
from .mae import PretrainConfig, Pretrainer, pretrain
from .trainer import TrainConfig, Trainer, train

__all__ = [
    "NavDataset",
    "Trajectory",
    "load_trajectories",
    "read_traj_data",
    "sample_targets",
    "pignav_loss",
    "loss_terms",
    "pose_distance",
    "TrainConfig",
    "Trainer",
    "train",
    "PretrainConfig",
    "Pretrainer",
    "pretrain",
]
