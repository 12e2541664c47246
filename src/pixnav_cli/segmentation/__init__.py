"""Learned perception (`--perception learned`): a small segmentation network trained on our houses' labels.

- `frames`: labelled frames rendered from a split's houses, with the camera randomised (resumable shards);
- `model`: `SegNet`, a small U-Net, and `Segmenter`, which loads a checkpoint and labels an RGB image;
- `train`: the training loop (resumable);
- `metrics`: per-class IoU and per-view detection precision and recall.
"""
