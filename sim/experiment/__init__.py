"""In-process experiments: plant and controllers in one loop, no networking (`tidehold-experiment`)."""
