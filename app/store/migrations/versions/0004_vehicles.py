"""vehicles: user vehicle documents posted to /v1/vehicles (document and summary as JSON text).

Revision ID: 0004
Revises: 0003
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0004"
down_revision = "0003"
branch_labels = None
depends_on = None


def upgrade() -> None:
    have = set(sa.inspect(op.get_bind()).get_table_names())
    if "vehicles" not in have:  # a store from before migrations may have it (same columns)
        op.create_table(
            "vehicles",
            sa.Column("id", sa.String(64), primary_key=True),
            sa.Column("created_at", sa.Float, nullable=False),
            sa.Column("name", sa.String(200), nullable=False),
            sa.Column("document_json", sa.Text, nullable=False),
            sa.Column("summary_json", sa.Text, nullable=False),
        )


def downgrade() -> None:
    op.drop_table("vehicles")
