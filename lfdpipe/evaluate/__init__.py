"""Evaluation of lfdpipe's results against ground truth: the segmentation against the true phases."""
