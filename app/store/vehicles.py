"""Stored user vehicles (``POST /v1/vehicles``)."""

from __future__ import annotations

import json
import time
from typing import Any

from sqlalchemy import (
    delete,
    func,
    select,
)

from app.store.base import StoreBase
from app.store.tables import vehicles


class VehicleStore(StoreBase):
    """The user vehicles of a :class:`app.store.Store`.

    With API keys every call is scoped to one key (``api_key_id``): a key sees, counts and
    deletes only the vehicles it stored. ``None``: the server runs without keys, all are one's."""

    @staticmethod
    def _owned(api_key_id: str | None) -> list[Any]:
        return [] if api_key_id is None else [vehicles.c.api_key_id == api_key_id]

    def save_vehicle(
        self,
        vehicle_id: str,
        document: dict[str, Any],
        summary: dict[str, Any],
        api_key_id: str | None = None,
    ) -> float:
        now = time.time()
        with self._tx() as db:
            db.execute(
                vehicles.insert().values(
                    id=vehicle_id,
                    created_at=now,
                    name=str(document.get("name", ""))[:200],
                    document_json=json.dumps(document),
                    summary_json=json.dumps(summary),
                    api_key_id=api_key_id,
                )
            )
        return now

    def get_vehicle(
        self, vehicle_id: str, api_key_id: str | None = None
    ) -> tuple[float, dict[str, Any]] | None:
        """(created_at, document) of a stored vehicle, or None (with ``api_key_id``: also None
        for another key's vehicle)."""
        with self._tx() as db:
            row = db.execute(
                select(vehicles.c.created_at, vehicles.c.document_json).where(
                    vehicles.c.id == vehicle_id, *self._owned(api_key_id)
                )
            ).first()
        return None if row is None else (row.created_at, json.loads(row.document_json))

    def list_vehicles(self, api_key_id: str | None = None) -> list[dict[str, Any]]:
        """Summaries of the stored vehicles (of one key), oldest first."""
        with self._tx() as db:
            rows = db.execute(
                select(vehicles.c.summary_json)
                .where(*self._owned(api_key_id))
                .order_by(vehicles.c.created_at, vehicles.c.id)
            ).all()
        return [json.loads(r.summary_json) for r in rows]

    def vehicle_ids(self, api_key_id: str | None = None) -> list[str]:
        with self._tx() as db:
            return [
                r.id
                for r in db.execute(
                    select(vehicles.c.id)
                    .where(*self._owned(api_key_id))
                    .order_by(vehicles.c.created_at, vehicles.c.id)
                )
            ]

    def count_vehicles(self, api_key_id: str | None = None) -> int:
        with self._tx() as db:
            return int(
                db.execute(
                    select(func.count()).select_from(vehicles).where(*self._owned(api_key_id))
                ).scalar_one()
            )

    def delete_vehicle(self, vehicle_id: str, api_key_id: str | None = None) -> bool:
        with self._tx() as db:
            return (
                db.execute(
                    delete(vehicles).where(vehicles.c.id == vehicle_id, *self._owned(api_key_id))
                ).rowcount
                > 0
            )
