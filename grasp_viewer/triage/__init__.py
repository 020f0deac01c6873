"""Two runs on the same detections compared, for failure-case analysis: the data model of a diff and its
causes (model), the comparison (compare), the causes of each ID switch and fragmentation
(switch_causes, fragment_causes), and the diff service that makes and digests the runs (service)."""
