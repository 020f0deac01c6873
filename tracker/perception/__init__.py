"""Perception providers: detections, depth, masks, ReID embeddings and intrinsics for each frame.

Real model adapters (YOLOX and ReID through onnxruntime, Depth Anything V2 through transformers,
EfficientTAM) load local weights only; offline providers (det files, precomputed maps, geometric depth
priors, GrabCut, synthetic ground truth) run anywhere. Heavy libraries are imported inside adapters.
"""
