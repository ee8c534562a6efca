"""Evaluation of lfdpipe's results against ground truth (segmentation now; replay later)."""
