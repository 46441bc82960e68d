"""The paper regenerated: its published values (``values``) and the report that sets rotplate beside them (``report``)."""
