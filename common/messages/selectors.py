"""Selector parameters (``key?name=value;…``) a queryable accepts, checked before its handler runs.

``zgrasp.common.transport.serve`` validates the parameters of every query on a key listed in
:data:`SELECTORS` (relative to ``zgrasp/<robot>/``); a bad one gets a ``bad_request`` reply naming it.
"""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field, model_validator

MAX_VIEWS = 5  # views per episode (the paper: at most two)
MAX_ALTERNATIVES = 16  # next-best answers the planner ranks on one cloud
NAME_PATTERN = r"^[a-z][a-z0-9_]{0,31}$"


class PlanSelector(BaseModel):
    """``planner/plan``: ``view_index`` (views already used), ``max_views``, ``alternative`` (answers
    the caller could not execute), ``planner`` (a planner's name; the planner says which it knows)."""

    model_config = ConfigDict(extra="forbid")

    view_index: int | None = Field(None, ge=0, lt=MAX_VIEWS)
    max_views: int | None = Field(None, ge=1, le=MAX_VIEWS)
    alternative: int | None = Field(None, ge=0, le=MAX_ALTERNATIVES)
    planner: str | None = Field(None, pattern=NAME_PATTERN)

    @model_validator(mode="after")
    def _view_within_views(self) -> "PlanSelector":
        if self.view_index is not None and self.max_views is not None and self.view_index >= self.max_views:
            raise ValueError(f"view_index {self.view_index} must be below max_views {self.max_views}")
        return self


SELECTORS: dict[str, type[BaseModel]] = {"planner/plan": PlanSelector}
