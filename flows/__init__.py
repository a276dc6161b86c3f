"""radarflow.flows: Prefect flows wiring the catalog to the ops."""
